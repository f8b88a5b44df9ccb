"""What a descent env is built from: :class:`EnvConfig` (SI units) and the constants of
its observation and planners."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, fields

import numpy as np

from descent_env.errors import check_number, check_range_pair
from descent_env.physics.params import RiderBike, preset

_PAIRS = ("_range", "_range_kg", "_range_m2", "_range_w", "_radius_m", "_width_m", "_grade", "_straight_m",
          "_angle_deg")  # fmt: skip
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
    # a forward request's scale (a_x > 0; None: ax_scale_mps2). The envelope clips a request
    # towards its interior point, so a forward request beyond the power limit (0.3-0.6 m/s²
    # at 10-20 m/s for the thesis rider) shrinks the lateral part with it: at 8 m/s², an
    # action (0.3, −0.5) at 14 m/s on l218-like's start applies 2.4 of its 7 m/s² to the side
    ax_forward_scale_mps2: float | None = None
    # True: the action is a share of the envelope instead (the square [-1, 1]² onto it about
    # its interior point: direction atan2(a_x, a_y), usage max(|a_x|, |a_y|)): every action
    # feasible, none clipped, the edge of the action box the edge of the envelope
    envelope_action: bool = False
    gg_margin_mps2: float = 0.0
    lateral_margin_m: float = 0.0
    stall_mps: float = 1.0
    slow_reference_mps: float = 2.0  # ending early costs the time still to go at this speed
    # × that penalty (a lump of −900 is cut by reward normalisation + a ±10 clip); below
    # slow_reference_mps / the ride's mean speed (~0.12) a crash is cheaper than riding on:
    # at 0.01 PPO learns to crash at once (docs/BENCHMARK.md); 0 drops it
    crash_penalty_scale: float = 1.0
    # True: + the centerline's quasi-steady time over each step (τ_qss(s') − τ_qss(s); at an
    # episode's end the QSS time still to go): a riding step's reward is then the time lost
    # against that speed, the critics' targets near 0. Potential-based shaping (Ng, Harada &
    # Russell 1999, Φ = −T_qss to go, Φ = 0 at the end; undiscounted): an ended episode's
    # return changes by a constant of its start, the same policies are fastest (a
    # discounted learner's only in an ending's lump). For training; evaluations score −Δt
    qss_shaping: bool = False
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
    # the road with this horizontal error (m, std; road.survey.surveyed_road), the ride from the road
    survey_noise_m: float = 0.0
    survey_seed: int = 0
    # on procedural roads: the share of the pool's roads seen through a survey (each its own)
    survey_share: float = 1.0
    # a sixth preview channel: the centerline's quasi-steady speed limit (descent_env.planning.qss)
    speed_preview: bool = False
    # two more: the minimum-curvature line's offset and its quasi-steady speed (descent_env.planning.line)
    line_preview: bool = False
    # > 0: residual RL over a planner. The action corrects the line controller's (heuristic.
    # LineController, planned on the map): applied = the line's + this × action, in the
    # action scales' units (before the envelope clips)
    residual_line_scale: float = 0.0
    # the residual's line controller's g-g margin (on top of gg_margin_mps2): a wider margin,
    # a slower base that finishes more roads (the line at 0.5 rides every test road but one,
    # at 0.3 it crashes on Arcalis, docs/BENCHMARK.md), leaving the agent the speed to find
    residual_line_margin_mps2: float = LINE_MARGIN_MPS2
    # observation 1 is χ / this: π/2 maps the crash limit to about ±1, but the heading errors
    # that matter on a 3 m road (1-3°) then read ±0.01-0.03; 0.1 rad reads them ±0.2-0.5
    heading_scale_rad: float = math.pi / 2

    @property
    def forward_scale_mps2(self) -> float:
        """The acceleration a forward action of 1 asks for: ``ax_forward_scale_mps2``, or
        ``ax_scale_mps2`` where that is None (resolved here, not stored, so that
        ``dataclasses.replace(cfg, ax_scale_mps2=...)`` moves it too)."""
        return self.ax_scale_mps2 if self.ax_forward_scale_mps2 is None else self.ax_forward_scale_mps2

    def __post_init__(self) -> None:
        def num(name: str, low: float, high: float, **kw) -> None:
            check_number(f"EnvConfig.{name}", getattr(self, name), low, high, **kw)

        def pair(name: str, low: float, high: float) -> None:
            check_range_pair(f"EnvConfig.{name}", getattr(self, name), low, high)

        if isinstance(self.road, os.PathLike):
            object.__setattr__(self, "road", os.fspath(self.road))
        if isinstance(self.rider, str):
            object.__setattr__(self, "rider", preset(self.rider))
        for name in ("preview_m", "road_pool", *(f.name for f in fields(self) if f.name.endswith(_PAIRS))):
            value = getattr(self, name)
            if isinstance(value, list | np.ndarray):  # from JSON or numpy: the tuple it stands for
                object.__setattr__(
                    self, name, tuple(value.tolist() if isinstance(value, np.ndarray) else value)
                )
        if not isinstance(self.road, str) or not self.road:
            raise ValueError(f"EnvConfig.road: must be a road's name or file, got {self.road!r}")
        if not isinstance(self.rider, RiderBike):
            raise ValueError(f"EnvConfig.rider: must be a RiderBike or a preset's name, got {self.rider!r}")
        num("ds_m", 0.0, 50.0, low_open=True)
        num("substeps", 1, 100, integer=True)
        num("v0_mps", 0.0, 60.0, low_open=True)
        num("n0_m", -50.0, 50.0)
        if not isinstance(self.preview_m, tuple) or not self.preview_m:
            raise ValueError(
                f"EnvConfig.preview_m: must be a non-empty tuple of distances, got {self.preview_m!r}"
            )
        for d in self.preview_m:
            check_number("EnvConfig.preview_m", d, 0.0, 10_000.0)
        num("ax_scale_mps2", 0.0, 100.0, low_open=True)
        num("ay_scale_mps2", 0.0, 100.0, low_open=True)
        num("ax_forward_scale_mps2", 0.0, 100.0, low_open=True, optional=True)
        if self.ax_forward_scale_mps2 is not None:
            object.__setattr__(self, "ax_forward_scale_mps2", float(self.ax_forward_scale_mps2))
        num("gg_margin_mps2", 0.0, 10.0)
        num("lateral_margin_m", 0.0, 10.0)
        num("stall_mps", 0.0, 10.0)
        if not self.v0_mps > self.stall_mps:
            raise ValueError(f"EnvConfig.v0_mps: must exceed stall_mps ({self.stall_mps}), got {self.v0_mps}")
        num("slow_reference_mps", 0.1, 100.0)  # a crash costs the time to go at this speed: > 0
        num("crash_penalty_scale", 0.0, 100.0)
        num("max_steps", 1, 10**8, integer=True, optional=True)
        pair("mu_range", 0.2, 1.4)  # the g-g table's μ range
        pair("mass_range_kg", 20.0, 500.0)
        pair("cda_range_m2", 0.01, 5.0)
        pair("power_range_w", 0.0, 5000.0)
        num("preview_noise", 0.0, 10.0)
        num("procedural_length_m", 50.0, 100_000.0)
        pair("procedural_radius_m", 2.0, 10_000.0)
        pair("procedural_width_m", 1.0, 50.0)
        pair("procedural_grade", -0.3, 0.3)
        pair("procedural_straight_m", 0.0, 10_000.0)
        pair("procedural_angle_deg", 1.0, 360.0)
        num("procedural_pool", 0, 100_000, integer=True)
        if not isinstance(self.road_pool, tuple) or not all(isinstance(r, str) and r for r in self.road_pool):
            raise ValueError(f"EnvConfig.road_pool: must be a tuple of road names, got {self.road_pool!r}")
        num("survey_noise_m", 0.0, 50.0)
        num("survey_seed", 0, 2**63 - 1, integer=True)
        num("survey_share", 0.0, 1.0)
        if self.survey_share != 1.0 and not (self.procedural and self.survey_noise_m > 0):
            raise ValueError(
                f"EnvConfig.survey_share: {self.survey_share} is the share of procedural roads seen "
                "through a survey: it needs procedural=True and survey_noise_m > 0"
            )
        num("residual_line_scale", 0.0, 10.0)
        num("residual_line_margin_mps2", 0.0, 10.0)
        num("heading_scale_rad", 0.0, math.pi, low_open=True)
        if self.envelope_action is True and self.residual_line_scale > 0:
            raise ValueError(
                "EnvConfig.envelope_action: the residual action (residual_line_scale > 0) corrects the line "
                "controller's in the action scales' units; it cannot be a share of the envelope"
            )
        for name in (
            "random_start",
            "procedural",
            "speed_preview",
            "line_preview",
            "qss_shaping",
            "envelope_action",
        ):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"EnvConfig.{name}: must be True or False, got {getattr(self, name)!r}")
        # numbers as the fields' own types (numpy scalars, 2.0 for an integer field)
        for name in ("substeps", "max_steps", "procedural_pool", "survey_seed"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, int(getattr(self, name)))
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(f.default, float) and not isinstance(value, bool):
                object.__setattr__(self, f.name, float(value))
            elif f.name == "preview_m" or f.name.endswith(_PAIRS):
                if value is not None:
                    object.__setattr__(self, f.name, tuple(float(v) for v in value))


def require_scaled_actions(cfg: EnvConfig, who: str) -> None:
    """Refuse ``who`` (a controller that asks for accelerations as shares of the action
    scales) an env whose action is a share of the envelope (``envelope_action``)."""
    if cfg.envelope_action:
        raise ValueError(
            f"{who}: asks for accelerations in the action scales' units; this env's action is a share of "
            "the envelope (envelope_action=True)"
        )


def scaled_action(cfg: EnvConfig, ax_mps2, ay_mps2) -> np.ndarray:
    """The action (a_x, a_y) that asks for these accelerations (m/s², scalars or arrays:
    stacked on the last axis), in ``cfg``'s action scales: a_x over
    :attr:`EnvConfig.forward_scale_mps2` forward, over ``ax_scale_mps2`` braking; a_y over
    ``ay_scale_mps2``. Not clipped: the env clips an action to [−1, 1], so a request beyond
    a scale is asked for at the scale."""
    ax, ay = np.asarray(ax_mps2, dtype=float), np.asarray(ay_mps2, dtype=float)
    forward = np.where(ax > 0, cfg.forward_scale_mps2, cfg.ax_scale_mps2)
    return np.stack([ax / forward, ay / cfg.ay_scale_mps2], axis=-1)


def preview_channels(cfg: EnvConfig) -> int:
    """Channels per preview point: 5 of the road, + the speed and the line channels."""
    return 5 + int(cfg.speed_preview) + 2 * int(cfg.line_preview)


def step_cap(cfg: EnvConfig, length_m: float) -> int:
    """The truncation cap of an episode on a road of ``length_m``: ``max_steps``, or 4 × its steps."""
    return cfg.max_steps or int(4 * length_m / cfg.ds_m) + 10
