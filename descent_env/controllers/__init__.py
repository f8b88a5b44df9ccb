"""Controllers that ride the env without learning: the heuristic centerline rider, the
line planner (``heuristic``), and the replay of any plan with light feedback (``replay``).

May import: ``descent_env.env`` and everything it may.
"""
