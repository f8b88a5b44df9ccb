"""Plans on a road without optimal control over the dynamics: the quasi-steady speed
profile along a line (``qss``), the minimum-curvature line (``line``, a QP), and the
feedback law that tracks a plan (``tracking``).

May import: ``descent_env.physics``, ``.road``, ``.envelope``, ``.errors``.
"""
