"""The Gymnasium environment: :class:`DescentEnv` (one rider), :class:`DescentVectorEnv`
(N riders, the same compiled step), their :class:`EnvConfig`, the array core they share
(``advance``, ``observe``, what they read of a road) and the rendering.

May import: ``descent_env.physics``, ``.road``, ``.envelope``, ``.planning``,
``.figures`` (rendering, lazily), ``.errors``.
"""

from descent_env.env.config import (
    LINE_INSET_M,
    LINE_MARGIN_MPS2,
    OBS_BOUND,
    EnvConfig,
    preview_channels,
    require_scaled_actions,
    scaled_action,
    step_cap,
)
from descent_env.env.core import advance, extra_channels, line_plan, observe, qss_speed, road_args, road_line
from descent_env.env.scalar import DescentEnv
from descent_env.env.vector import DescentVectorEnv

__all__ = [
    "LINE_INSET_M", "LINE_MARGIN_MPS2", "OBS_BOUND", "DescentEnv", "DescentVectorEnv", "EnvConfig",
    "advance", "extra_channels", "line_plan", "observe", "preview_channels", "qss_speed",
    "require_scaled_actions", "road_args", "road_line", "scaled_action", "step_cap",
]  # fmt: skip
