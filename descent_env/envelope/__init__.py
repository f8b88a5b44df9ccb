"""The steady-motion g-g envelope of a rider and bike: the tyre model and its NLP
(``model``), the exact reduced table built from it and cached (``build``), the fast queries
and clip (:class:`Envelope`, ``query``), and the check against the full NLP (``verify``).

May import: ``descent_env.physics``, ``descent_env.paths``, ``descent_env.files``, ``descent_env.errors``.
"""

from descent_env.envelope.query import Envelope

__all__ = ["Envelope"]
