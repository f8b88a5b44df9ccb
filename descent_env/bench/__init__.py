"""The benchmark: versioned suites of tasks with held-out real roads (``suite``), the
reference optima stored with the package (``optima``), and one evaluation entry for any
policy (``evaluate``).

May import: ``descent_env.env`` and everything it may.
"""

from descent_env.bench.evaluate import PolicySource, evaluate, resolve_policy
from descent_env.bench.suite import DEFAULT_SUITE, SUITES, Task, tasks

__all__ = ["DEFAULT_SUITE", "SUITES", "PolicySource", "Task", "evaluate", "resolve_policy", "tasks"]
