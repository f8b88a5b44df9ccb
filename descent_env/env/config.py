"""What a descent env is built from: :class:`EnvConfig` (SI units) and the constants of
its observation and planners."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from descent_env.physics.params import RiderBike, preset

OBS_BOUND = 10.0
LINE_INSET_M = 0.5  # the line preview's line keeps this (plus lateral_margin_m) inside each edge
LINE_MARGIN_MPS2 = 0.3  # the line controller's g-g margin on top of gg_margin_mps2


@dataclass(frozen=True)
class EnvConfig:
    """Everything a :class:`DescentEnv` is built from (SI units)."""

    road: str = "l218-like"
    rider: RiderBike = field(default_factory=lambda: preset("thesis"))
    ds_m: float = 2.0
    substeps: int = 1  # RK4 steps per ds
    v0_mps: float = 10.0
    n0_m: float = 0.0
    random_start: bool = False  # start at a random s (curriculum), no faster than the QSS speed there
    preview_m: tuple[float, ...] = tuple(float(d) for d in range(0, 151, 10))
    # action 1 → these accelerations (the envelope clips). They must reach past the envelope:
    # 8 m/s² is beyond the thesis rider's stoppie and wheelie limits; 14 m/s² laterally is
    # μ = 1.4 (the table's top) — at 10, riders with μ ≥ 0.9 could not be steered round bends.
    ax_scale_mps2: float = 8.0
    ay_scale_mps2: float = 14.0
    gg_margin_mps2: float = 0.0
    lateral_margin_m: float = 0.0
    stall_mps: float = 1.0
    slow_reference_mps: float = 2.0  # ending early costs the time still to go at this speed
    max_steps: int | None = None  # default: 4 × the road's steps
    # domain randomisation per episode: (low, high) ranges, None keeps the rider's value
    mu_range: tuple[float, float] | None = None
    mass_range_kg: tuple[float, float] | None = None
    cda_range_m2: tuple[float, float] | None = None
    power_range_w: tuple[float, float] | None = None
    preview_noise: float = 0.0  # std of Gaussian noise on the (scaled) preview, noisy road data
    procedural: bool = False  # a new random road (road_synthetic.procedural_road) every episode
    procedural_length_m: float = 1500.0
    procedural_radius_m: tuple[float, float] = (8.0, 150.0)  # the bends' radii (log-uniform)
    procedural_width_m: tuple[float, float] = (4.0, 7.0)
    procedural_grade: tuple[float, float] = (0.02, 0.12)  # downhill positive
    procedural_straight_m: tuple[float, float] = (15.0, 300.0)
    procedural_angle_deg: tuple[float, float] = (20.0, 180.0)  # each bend's turn
    procedural_pool: int = 0  # > 0: draw among this many seeded roads, each built once (fast resets)
    # named roads (bundled or files) in the pool beside the procedural ones, drawn by length
    road_pool: tuple[str, ...] = ()
    # noisy road data: the preview (and the OCP controllers' plans) come from a GPS survey of
    # the road with this horizontal error (m, std; road_survey.surveyed_road), the ride from the road
    survey_noise_m: float = 0.0
    survey_seed: int = 0
    # a sixth preview channel: the centerline's quasi-steady speed limit (descent_env.qss)
    speed_preview: bool = False
    # two more: the minimum-curvature line's offset and its quasi-steady speed (descent_env.line)
    line_preview: bool = False
    # > 0: residual RL over a planner. The action corrects the line controller's (heuristic.
    # LineController, planned on the map): applied = the line's + this × action, in the
    # action scales' units (before the envelope clips)
    residual_line_scale: float = 0.0
    # observation 1 is χ / this: π/2 maps the crash limit to about ±1, but the heading errors
    # that matter on a 3 m road (1-3°) then read ±0.01-0.03; 0.1 rad reads them ±0.2-0.5
    heading_scale_rad: float = math.pi / 2


def preview_channels(cfg: EnvConfig) -> int:
    """Channels per preview point: 5 of the road, + the speed and the line channels."""
    return 5 + int(cfg.speed_preview) + 2 * int(cfg.line_preview)


def step_cap(cfg: EnvConfig, length_m: float) -> int:
    """The truncation cap of an episode on a road of ``length_m``: ``max_steps``, or 4 × its steps."""
    return cfg.max_steps or int(4 * length_m / cfg.ds_m) + 10
