"""Recorded rides on a road: fixes mapped to (s, n), the downhill runs between two gates
and their times (``runs``).

May import: ``descent_env.road``, ``descent_env.physics``, ``descent_env.errors``.
"""
