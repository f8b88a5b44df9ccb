"""descent_env: the road model, the shared dynamics, the g-g envelope and the Gymnasium env.

Importing the package registers ``descent_env/Descent-v0`` (``l218-like``), one id per
bundled road, ``descent_env/Descent-<road>-v0``, and ``descent_env/Descent-procedural-v0``;
one per task of the benchmark's suites, ``descent_env/Bench-<task>-v1`` (:mod:`descent_env.bench`);
each with the batched vector entry point (``gym.make_vec(..., vectorization_mode=
"vector_entry_point")``; procedural roads batch as a ``procedural_pool``).
"""

from gymnasium.envs.registration import register as _register

from descent_env.bench.suite import SUITES as _SUITES
from descent_env.road.bundled import BUNDLED as _BUNDLED

_register(
    id="descent_env/Descent-v0",
    entry_point="descent_env.env:DescentEnv",
    vector_entry_point="descent_env.env:DescentVectorEnv",
)
for _name in _BUNDLED:
    _register(
        id=f"descent_env/Descent-{_name}-v0",
        entry_point="descent_env.env:DescentEnv",
        vector_entry_point="descent_env.env:DescentVectorEnv",
        kwargs={"road": _name},
    )
_register(
    id="descent_env/Descent-procedural-v0",
    entry_point="descent_env.env:DescentEnv",
    vector_entry_point="descent_env.env:DescentVectorEnv",
    kwargs={"procedural": True},
)
for _suite, _tasks in _SUITES.items():  # the benchmark's tasks: descent_env/Bench-<task>-v1
    for _task in _tasks:
        _register(
            id=_task.gym_id(_suite),
            entry_point="descent_env.env:DescentEnv",
            vector_entry_point="descent_env.env:DescentVectorEnv",
            kwargs=_task.env_kwargs(),
        )
