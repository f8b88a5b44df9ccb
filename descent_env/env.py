"""The descent as a Gymnasium task: a thin shell over the shared dynamics and envelope."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace
from typing import Any

import gymnasium as gym
import numpy as np

from descent_env import kernels
from descent_env.envelope import Envelope
from descent_env.line import min_curvature_line
from descent_env.params import RiderBike, preset
from descent_env.qss import QssProfile, qss_profile
from descent_env.road import Road
from descent_env.road_survey import surveyed_road
from descent_env.road_synthetic import procedural_road
from descent_env.roads import load_road
from descent_env.tracking import plan_columns, tracking_accel

OBS_BOUND = 10.0
LINE_INSET_M = 0.5  # the line preview's line keeps this (plus lateral_margin_m) inside each edge
LINE_MARGIN_MPS2 = 0.3  # the line controller's g-g margin on top of gg_margin_mps2
_HERE = kernels.ROAD_COLUMNS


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


class DescentEnv(gym.Env):
    """Descent-v0: ride a 3D road as fast as possible.

    ## Description
    A rider and bike (point mass with the steady-motion g-g envelope of the thesis) on a
    ribbon road. The state (n, χ, v: offset, heading against the surface, speed in space)
    follows the spatial state equations of ``descent_env.dynamics`` (the exact kinematics
    of a point on the ribbon surface, the same code the OCP uses), integrated with RK4 over
    a fixed Δs while the action is held. The optimum of the same problem is the OCP's
    (``ocp.min_time``): a true optimum to measure learned policies against.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: (a_x, a_y) as fractions of ``ax_scale_mps2`` and
    ``ay_scale_mps2`` (forward and left positive). The request is clipped onto the local
    envelope (``Envelope.clip``: along the ray to its interior point; feasible requests
    are kept). NaN actions raise ``ValueError``. With ``residual_line_scale`` = c > 0 the
    action corrects a planner's (residual RL): the request is the line controller's
    (:class:`~descent_env.heuristic.LineController`, its plan :func:`line_plan` on the map,
    tracked by :func:`~descent_env.tracking.tracking_accel`) plus c × the action, in the
    same units, clipped to ±1 of the scales; a zero action rides as the line controller.

    ## Observation Space
    ``Box(-10, 10, (8 + C P,), float32)``, P preview points of C channels (5; 6 with
    ``speed_preview``; 2 more with ``line_preview``):
    0 lateral position 2n/(w_l + w_r) − (w_l − w_r)/(w_l + w_r) (−1 right edge, +1 left);
    1 heading error χ/``heading_scale_rad`` (default π/2); 2 speed v/20 m/s; 3-6 the
    envelope's reach about its interior point in m/s² / g: braking, accelerating, left,
    right; 7 progress s/L; then at each preview distance d (default 0, 10, ..., 150 m):
    Ω_z·20 m, pitch·5, bank·5, w_l/5 m, w_r/5 m; with ``speed_preview`` then, at each d,
    the fastest quasi-steady speed along the map's centerline / 20 m/s
    (:func:`descent_env.qss.qss_profile`, the configured rider and ``gg_margin_mps2``:
    where the envelope lets one ride the centerline, braking in time for what lies ahead;
    held at the finish); with ``line_preview`` then, at each d, the map's minimum-curvature
    line (:func:`descent_env.line.min_curvature_line`, :data:`LINE_INSET_M` plus
    ``lateral_margin_m`` inside the edges) as a lateral position scaled like entry 0, and
    the quasi-steady speed along that line / 20 m/s. Clipped to ±10. Noisy road data: with
    ``survey_noise_m`` > 0 the preview is read from a GPS survey of the road
    (:func:`descent_env.road_survey.surveyed_road`, seeded by ``survey_seed``;
    ``env.map_road``) while the rider rides, and entries 0-7 describe, the true road;
    ``preview_noise`` adds white noise on the scaled road preview instead.

    ## Rewards
    −Δt (s) per step, so an episode's return is minus its time. Ending early never pays:
    a crash or a stall adds −(distance still to go) / ``slow_reference_mps`` (2 m/s, far
    slower than any finish).

    ``procedural=True`` draws a new random descent (``procedural_road``) every episode from
    the env's seeded generator (the id ``descent_env/Descent-procedural-v0``);
    ``procedural_pool=K`` draws among K fixed seeds instead, each road built once per
    process (building one takes longer than a short episode: this is for training);
    ``procedural_radius_m``, ``procedural_width_m``, ``procedural_grade``,
    ``procedural_straight_m`` and ``procedural_angle_deg`` set the ranges of the bends'
    radii, the widths, the grades, the straights' lengths and the bends' turns.
    ``road_pool`` adds named roads (bundled or files) to the pool: an episode rides one of
    them with their share of the pool's length (each procedural road counted at
    ``procedural_length_m``), else a procedural one.

    ## Starting State
    s = 0, n = n0, χ = 0, v = v0. With ``random_start``, s is uniform over the first 80 %
    of the road and v = min(v0, the centerline's quasi-steady speed there, scaled by
    √(μ/μ_rider) for a randomised μ): a start in a hairpin is slow enough to ride it. With
    ``mu_range``, ``mass_range_kg``, ``cda_range_m2``, ``power_range_w`` the rider is drawn
    anew each episode (``info["rider"]``); the envelope's table covers μ 0.2-1.4.

    ## Episode End
    Terminated: the finish line (s = L), a crash (the rider leaves the road, less the
    lateral margin, or turns backwards, |χ| ≥ 85°), a stall (v falls below ``stall_mps``
    within the step: the rider stops there, the state as the step began).
    Truncated: the step cap only (default 4 × L / Δs).

    ## Arguments
    ``gym.make("descent_env/Descent-v0", road=..., rider=..., ...)`` with the fields of
    :class:`EnvConfig` as keyword arguments (``rider`` a ``RiderBike`` or a preset name).

    ## Rendering
    ``render_mode="rgb_array"``: ``render()`` returns a 640x480 RGB plan view (road edges,
    the rider and its trail, speed and time); ``"human"`` draws it in a matplotlib window.

    ## Version History
    v0: first release (centerline kinematics); since 0.2 the exact kinematics of a point on
    the ribbon surface (docs/PHYSICS.md): off the centerline the loads differ by up to a
    few tenths of m/s², and each road's optimum is 0.2-0.3 % faster.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(
                f"DescentEnv: render_mode {render_mode!r}; choose from {self.metadata['render_modes']}"
            )
        self.render_mode = render_mode
        self._view = None
        self._trail: list[np.ndarray] = []
        if isinstance(kwargs.get("rider"), str):
            kwargs["rider"] = preset(kwargs["rider"])
        if "preview_m" in kwargs:
            kwargs["preview_m"] = tuple(float(d) for d in kwargs["preview_m"])
        self.config = cfg = replace(EnvConfig(), **kwargs)
        self.road: Road = _procedural(0, cfg, pooled=False) if cfg.procedural else load_road(cfg.road)
        if cfg.survey_noise_m and cfg.procedural:
            raise ValueError("DescentEnv: survey_noise_m needs a fixed road, not procedural roads")
        if cfg.road_pool and not (cfg.procedural and cfg.procedural_pool):
            raise ValueError(
                "DescentEnv: road_pool joins a procedural pool (procedural=True, procedural_pool=K)"
            )
        self._named_pool = [load_road(name) for name in cfg.road_pool]
        self.map_road: Road = surveyed_road(self.road, cfg.survey_noise_m, seed=cfg.survey_seed)
        self._base_envelope = Envelope.for_rider(cfg.rider)
        self.envelope = self._base_envelope
        self._check(cfg)
        self.preview = np.asarray(cfg.preview_m, dtype=float)
        n_obs = 8 + preview_channels(cfg) * len(self.preview)
        self.observation_space = gym.spaces.Box(-OBS_BOUND, OBS_BOUND, (n_obs,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.max_steps = _step_cap(cfg, self.road.length_m)
        self._state = np.zeros(4)  # n, χ, v, t
        self._s = 0.0
        self._steps = 0

    def _check(self, cfg: EnvConfig) -> None:
        road = self.road
        if not (cfg.ds_m > 0 and cfg.substeps >= 1):
            raise ValueError(
                f"DescentEnv: ds_m must be > 0 and substeps >= 1, got {cfg.ds_m}, {cfg.substeps}"
            )
        if max(cfg.preview_m, default=0.0) > road.length_m:
            raise ValueError(
                f"DescentEnv: preview {max(cfg.preview_m)} m is longer than the road ({road.length_m:.0f} m)"
            )
        if (road.width_m <= 2 * cfg.lateral_margin_m).any():
            raise ValueError(
                f"DescentEnv: lateral margins 2 x {cfg.lateral_margin_m} m are wider than the road"
            )
        if not cfg.heading_scale_rad > 0:
            raise ValueError(f"DescentEnv: heading_scale_rad must be > 0, got {cfg.heading_scale_rad}")
        if not (cfg.v0_mps > cfg.stall_mps):
            raise ValueError(f"DescentEnv: v0_mps must exceed stall_mps, got {cfg.v0_mps}")
        if cfg.mu_range is not None and not (0.2 <= min(cfg.mu_range) <= max(cfg.mu_range) <= 1.4):
            raise ValueError(f"DescentEnv: mu_range {cfg.mu_range} must lie within the table's [0.2, 1.4]")

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        cfg = self.config
        if cfg.procedural:
            if cfg.procedural_pool:
                k = _draw_pool_road(self.np_random, cfg, self._named_pool)
                named = k >= cfg.procedural_pool
                self.road = (
                    self._named_pool[k - cfg.procedural_pool] if named else _procedural(k, cfg, pooled=True)
                )
            else:
                self.road = _procedural(int(self.np_random.integers(2**31)), cfg, pooled=False)
            self.map_road = self.road  # (no survey noise on procedural roads)
            self.max_steps = _step_cap(cfg, self.road.length_m)
        s0 = float(self.np_random.uniform(0, 0.8 * self.road.length_m)) if cfg.random_start else 0.0
        self._s = s0
        self._steps = 0
        draws = {
            field: float(self.np_random.uniform(*rng))
            for field, rng in (
                ("mu", cfg.mu_range),
                ("mass_kg", cfg.mass_range_kg),
                ("cda_m2", cfg.cda_range_m2),
                ("max_power_w", cfg.power_range_w),
            )  # fmt: skip
            if rng is not None
        }
        if draws:
            self.envelope = self._base_envelope.with_rider(replace(cfg.rider, **draws))
        v0 = cfg.v0_mps
        if cfg.random_start:
            v0 = _safe_start(self.road, self._base_envelope, cfg, s0, self.envelope.rider.mu)
        self._state = np.array([cfg.n0_m, 0.0, v0, 0.0])
        self._trail = [self.road.world(s0, cfg.n0_m)[:2]]
        if self.render_mode == "human":
            self.render()
        return self._observation(), {"s_m": s0, "t_s": 0.0, "rider": self.envelope.rider.as_dict()}

    def step(self, action):
        a = np.asarray(action, dtype=float).reshape(1, 2)
        if not np.isfinite(a).all():
            raise ValueError(f"DescentEnv.step: action must be finite, got {a.ravel().tolist()}")
        if self.config.residual_line_scale > 0:
            profile, plan = line_plan(self.map_road, self._base_envelope, self.config)
            a = _with_base(a, profile.s_m, plan, np.array([self._s]), self._state[None, :], self.config)
        out = advance(
            self.road, self.envelope, self.config, np.array([self._s]), self._state[None, :], a, None
        )
        self._state, self._s = out["y"][0], float(out["s"][0])
        self._steps += 1
        terminated = bool(out["crashed"][0] or out["stalled"][0] or out["finished"][0])
        truncated = bool(not terminated and self._steps >= self.max_steps)
        info = {
            k: (v[0].item() if v.ndim == 1 else tuple(v[0].tolist()))
            for k, v in out.items()
            if k not in ("y", "s")
        }
        info.update(
            t_s=float(self._state[3]), s_m=self._s, n_m=float(self._state[0]), v_mps=float(self._state[2])
        )
        if self.render_mode is not None:
            self._trail.append(self.road.world(self._s, self._state[0])[:2])
            if self.render_mode == "human":
                self.render()
        return self._observation(), float(out["reward"][0]), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """``rgb_array``: an (H, W, 3) uint8 plan view; ``human``: draws it in a window."""
        if self.render_mode is None:
            return None
        if self._view is None:
            from descent_env.render import EnvView

            self._view = EnvView(self.road, human=self.render_mode == "human")
        trail = np.array(self._trail) if self._trail else self.road.world(self._s, self._state[0])[None, :2]
        return self._view.draw(trail, float(self._state[2]), float(self._state[3]))

    def close(self) -> None:
        if self._view is not None:
            self._view.close()
            self._view = None

    # ------------------------------------------------------------------ helpers
    def _observation(self) -> np.ndarray:
        return observe(self.road, self.envelope, self.config, self.preview, np.array([self._s]),
                       self._state[None, :], None, [self.np_random], map_road=self.map_road,
                       extra=self._extra_table())[0]  # fmt: skip

    def _extra_table(self) -> np.ndarray | None:
        """The table of the current map's speed and line channels (None without them)."""
        cfg = self.config
        if preview_channels(cfg) == 5:
            return None
        return _extras(self.map_road, self._base_envelope, cfg)[1]

    def _plan_table(self) -> np.ndarray | None:
        """The line controller's plan on the current map (None without the residual)."""
        if not self.config.residual_line_scale > 0:
            return None
        return line_plan(self.map_road, self._base_envelope, self.config)[1]


class DescentVectorEnv(gym.vector.VectorEnv):
    """N riders stepped together: the same array core as :class:`DescentEnv` (``advance``,
    ``observe``), so each sub-env equals a DescentEnv seeded with ``seed + i``. All ride
    one road, or with ``procedural=True, procedural_pool=K`` each its own road of the pool
    (drawn at each reset as DescentEnv draws it): the K roads joined end to end into one
    ribbon (:func:`descent_env.road.concatenate`), every rider with its own start and finish
    line, so one road lookup serves all. Autoreset mode NEXT_STEP (Gymnasium's default): the
    step after an episode ends resets that rider, returns its first observation with reward
    0, and ignores its action. Randomised μ is per rider; mass, C_dA and power ranges are
    not supported here yet. ``info["s_m"]`` is along the joined road for a pool."""

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 8, **kwargs: Any) -> None:
        self.single = DescentEnv(**kwargs)
        cfg = self.single.config
        if cfg.procedural and not cfg.procedural_pool:
            raise ValueError(
                "DescentVectorEnv: fresh procedural roads every episode need DescentEnv; "
                "batch a pool of them with procedural_pool=K"
            )
        if any(r is not None for r in (cfg.mass_range_kg, cfg.cda_range_m2, cfg.power_range_w)):
            raise ValueError(
                "DescentVectorEnv: only mu_range is randomised per rider; use DescentEnv for the others"
            )
        self.num_envs = n = int(num_envs)
        self.config, self.envelope = cfg, self.single.envelope
        if cfg.procedural:
            from descent_env.road import concatenate

            roads = [_procedural(k, cfg, pooled=True) for k in range(cfg.procedural_pool)]
            self._pool_roads = roads = roads + self.single._named_pool
            self.road, self._starts, self._ends = concatenate(roads, f"{len(roads)} pooled roads")
            self.map_road = self.road
            base = self.single._base_envelope
            self._extra = (  # each road's own channels and plan, on its stretch of the joined grid
                _per_cell(self._joined(roads, lambda r: extra_channels(r, base, cfg)))
                if preview_channels(cfg) > 5 else None
            )  # fmt: skip
            plan = (lambda r: line_plan(r, base, cfg)[1]) if cfg.residual_line_scale > 0 else None
            self._plan = self._joined(roads, plan) if plan else None
        else:
            self.road, self.map_road = self.single.road, self.single.map_road
            self._starts, self._ends = np.zeros(1), np.array([self.road.length_m])
            self._extra, self._plan = self.single._extra_table(), self.single._plan_table()
        self.single_observation_space = self.single.observation_space
        self.single_action_space = self.single.action_space
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, n)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, n)
        self._rngs = [np.random.default_rng() for _ in range(n)]
        self._s = np.zeros(n)
        self._y = np.zeros((n, 4))
        self._mu = np.full(n, cfg.rider.mu)
        self._start, self._end = np.zeros(n), np.full(n, self._ends[0])  # each rider's own road
        self._max_steps = np.full(n, self.single.max_steps)
        self._steps = np.zeros(n, dtype=int)
        self._done = np.zeros(n, dtype=bool)

    def _joined(self, roads: list[Road], values) -> np.ndarray:
        """``values(road)`` (nodes, C) of each pool road, on its stretch of the joined grid."""
        joined, parts = self.road.s_m, []
        for r, a, b in zip(roads, self._starts, self._ends, strict=True):
            local = joined[np.searchsorted(joined, a - 1e-9) : np.searchsorted(joined, b + 1e-9)] - a
            parts.append(np.column_stack([np.interp(r.s_m[0] + local, r.s_m, c) for c in values(r).T]))
        return np.concatenate(parts)

    def _reset_one(self, i: int) -> None:
        cfg, rng = self.config, self._rngs[i]
        if cfg.procedural:  # the pool's road this rider draws, as DescentEnv.reset draws it
            k = _draw_pool_road(rng, cfg, self.single._named_pool)
            self._start[i], self._end[i] = self._starts[k], self._ends[k]
            self._max_steps[i] = _step_cap(cfg, self._end[i] - self._start[i])
        length = self._end[i] - self._start[i]
        self._s[i] = self._start[i] + (float(rng.uniform(0, 0.8 * length)) if cfg.random_start else 0.0)
        self._steps[i] = 0
        if cfg.mu_range is not None:
            self._mu[i] = float(rng.uniform(*cfg.mu_range))
        v0 = cfg.v0_mps
        if cfg.random_start:
            road = self._pool_roads[k] if cfg.procedural else self.road
            v0 = _safe_start(road, self.envelope, cfg, self._s[i] - self._start[i], self._mu[i])
        self._y[i] = (cfg.n0_m, 0.0, v0, 0.0)

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else list(seed)
            self._rngs = [gym.utils.seeding.np_random(sd)[0] for sd in seeds]
        for i in range(self.num_envs):
            self._reset_one(i)
        self._done[:] = False
        return self._obs(), {"s_m": self._s.copy(), "mu": self._mu.copy()}

    def step(self, actions):
        a = np.asarray(actions, dtype=float).reshape(self.num_envs, 2)
        if not np.isfinite(a[~self._done]).all():
            raise ValueError("DescentVectorEnv.step: actions must be finite")
        a = np.where(self._done[:, None], 0.0, a)
        live = ~self._done
        for i in np.flatnonzero(self._done):  # NEXT_STEP autoreset: these only reset now
            self._reset_one(i)
        out = self._advance(a)
        self._y = np.where(live[:, None], out["y"], self._y)
        self._s = np.where(live, out["s"], self._s)
        self._steps += live
        terminated = live & (out["crashed"] | out["stalled"] | out["finished"])
        truncated = live & ~terminated & (self._steps >= self._max_steps)
        reward = np.where(live, out["reward"], 0.0)
        self._done = terminated | truncated
        info = {k: out[k] for k in ("finished", "crashed", "stalled", "clipped", "usage")}
        info.update(t_s=self._y[:, 3].copy(), s_m=self._s.copy(), v_mps=self._y[:, 2].copy())
        return self._obs(), reward, terminated, truncated, info

    def _advance(self, actions: np.ndarray) -> dict[str, np.ndarray]:
        """One step of every rider (the core's ``advance``), each to its own finish line; the
        residual env's actions on top of the line controller's."""
        if self._plan is not None:
            actions = _with_base(actions, self.road.s_m, self._plan, self._s, self._y, self.config)
        return advance(self.road, self.envelope, self.config, self._s, self._y, actions, self._mu, self._end)

    def _obs(self) -> np.ndarray:
        mu = self._mu if self.config.mu_range is not None else None
        pool = (self._start, self._end) if self.config.procedural else (None, None)
        return observe(self.road, self.envelope, self.config, self.single.preview, self._s, self._y, mu,
                       self._rngs, *pool, map_road=self.map_road, extra=self._extra)  # fmt: skip


def _step_cap(cfg: EnvConfig, length_m: float) -> int:
    """The truncation cap of an episode on a road of ``length_m``: ``max_steps``, or 4 × its steps."""
    return cfg.max_steps or int(4 * length_m / cfg.ds_m) + 10


def _draw_pool_road(rng: np.random.Generator, cfg: EnvConfig, named: list[Road]) -> int:
    """The pool road of an episode: a procedural seed k < K (uniform), or K + j for the
    named road j, drawn with the named roads' share of the pool's length."""
    if not named:
        return int(rng.integers(cfg.procedural_pool))
    lengths = np.array([r.length_m for r in named])
    share = lengths.sum() / (lengths.sum() + cfg.procedural_pool * cfg.procedural_length_m)
    if rng.uniform() < share:
        return cfg.procedural_pool + int(rng.choice(len(named), p=lengths / lengths.sum()))
    return int(rng.integers(cfg.procedural_pool))


def _procedural(seed: int, cfg: EnvConfig, pooled: bool) -> Road:
    """The procedural road ``seed`` of ``cfg``'s distribution (a pool's roads built once)."""
    build = _pooled_road if pooled else procedural_road
    ranges = {name: tuple(getattr(cfg, f"procedural_{name}"))
              for name in ("radius_m", "width_m", "grade", "straight_m", "angle_deg")}  # fmt: skip
    return build(seed, cfg.procedural_length_m, **ranges)


def _safe_start(road: Road, envelope: Envelope, cfg: EnvConfig, s_m: float, mu: float) -> float:
    """A random start's speed: v0, or less where the centerline's quasi-steady speed at
    ``s_m`` is lower (scaled by √(μ/μ_rider) for a randomised μ: the friction limits')."""
    v_qss = float(np.interp(s_m, road.s_m, qss_speed(road, envelope, cfg.gg_margin_mps2)))
    return float(min(cfg.v0_mps, v_qss * np.sqrt(min(1.0, mu / envelope.rider.mu))))


_pooled_road = functools.lru_cache(maxsize=1024)(procedural_road)


# ---------------------------------------------------------------------- the array core
# Shared by DescentEnv (one rider) and DescentVectorEnv (N riders): one copy of the step.


def _road_args(road: Road) -> tuple[np.ndarray, np.ndarray]:
    """The road as the kernels read it: its per-cell table of ``kernels.ROAD_COLUMNS`` and
    its grid (``kernels.ROAD_FIELDS``)."""
    if "_kernel_args" not in road.__dict__:  # built once per road
        geom = [road.s_m[0], road.spacing_m, road.s_m.size - 1, float(road.closed)]
        road.__dict__["_kernel_args"] = (
            np.ascontiguousarray(road._stacked(_HERE)),
            np.array(geom, dtype=float),
        )
    return road.__dict__["_kernel_args"]


def qss_speed(road: Road, envelope: Envelope, margin_mps2: float = 0.0) -> np.ndarray:
    """The fastest quasi-steady speed (m/s) along ``road``'s centerline at its grid nodes
    (:func:`descent_env.qss.qss_profile`: lateral limit, then forward and backward passes),
    free at both ends; cached per road, rider and margin (the speed preview's source)."""
    cache = road.__dict__.setdefault("_qss_speed", {})
    key = (envelope.rider, margin_mps2)
    if key not in cache:
        cache[key] = qss_profile(road, envelope, margin_mps2=margin_mps2).v_mps
    return cache[key]


def road_line(road: Road, inset_m: float) -> np.ndarray:
    """:func:`~descent_env.line.min_curvature_line` of ``road``, cached per inset."""
    cache = road.__dict__.setdefault("_line", {})
    if inset_m not in cache:
        cache[inset_m] = min_curvature_line(road, inset_m)
    return cache[inset_m]


def line_plan(
    road: Road, envelope: Envelope, cfg: EnvConfig, margin_mps2: float = LINE_MARGIN_MPS2
) -> tuple[QssProfile, np.ndarray]:
    """The line controller's plan on ``road``: the minimum-curvature line (inset
    :data:`LINE_INSET_M` + ``lateral_margin_m``) at its quasi-steady speed from ``v0_mps``
    with ``gg_margin_mps2`` + ``margin_mps2``; (profile, its
    :func:`~descent_env.tracking.plan_columns`), cached per road, rider and options."""
    cache = road.__dict__.setdefault("_line_plan", {})
    inset, margin = LINE_INSET_M + cfg.lateral_margin_m, cfg.gg_margin_mps2 + margin_mps2
    key = (envelope.rider, inset, margin, cfg.v0_mps)
    if key not in cache:
        profile = qss_profile(
            road, envelope, n_m=road_line(road, inset), v0_mps=cfg.v0_mps, margin_mps2=margin
        )
        cache[key] = (profile, plan_columns(profile))
    return cache[key]


def _with_base(a: np.ndarray, s_grid: np.ndarray, plan: np.ndarray, s: np.ndarray, y: np.ndarray,
               cfg: EnvConfig) -> np.ndarray:  # fmt: skip
    """The residual env's action: the line controller's (as a share of the action scales),
    plus ``residual_line_scale`` × the agent's."""
    base = tracking_accel(s_grid, plan, s + 0.5 * cfg.ds_m, y) / [cfg.ax_scale_mps2, cfg.ay_scale_mps2]
    return base + cfg.residual_line_scale * a


def preview_channels(cfg: EnvConfig) -> int:
    """Channels per preview point: 5 of the road, + the speed and the line channels."""
    return 5 + int(cfg.speed_preview) + 2 * int(cfg.line_preview)


def extra_channels(road: Road, envelope: Envelope, cfg: EnvConfig) -> np.ndarray:
    """The preview channels beyond the road's five at ``road``'s nodes, scaled as observed
    (nodes, C − 5): the centerline's quasi-steady speed / 20 m/s (``speed_preview``), the
    minimum-curvature line's lateral position (as entry 0) and its quasi-steady speed / 20
    m/s (``line_preview``); cached per road, rider and margins."""
    return _extras(road, envelope, cfg)[0]


def _extras(road: Road, envelope: Envelope, cfg: EnvConfig) -> tuple[np.ndarray, np.ndarray]:
    """:func:`extra_channels` and their per-cell table (:func:`_per_cell`), built once per
    road, rider and margins (the observation reads the table every step)."""
    cache = road.__dict__.setdefault("_extra_channels", {})
    inset = LINE_INSET_M + cfg.lateral_margin_m
    key = (envelope.rider, cfg.gg_margin_mps2, inset, cfg.speed_preview, cfg.line_preview)
    if key not in cache:
        columns = [qss_speed(road, envelope, cfg.gg_margin_mps2) / 20.0] if cfg.speed_preview else []
        if cfg.line_preview:
            n = road_line(road, inset)
            wl, wr = road.width_left_m, road.width_right_m
            v = qss_profile(road, envelope, n_m=n, margin_mps2=cfg.gg_margin_mps2).v_mps
            columns += [(2 * n - (wl - wr)) / (wl + wr), v / 20.0]
        values = np.column_stack(columns) if columns else np.zeros((road.n_points, 0))
        cache[key] = (values, _per_cell(values))
    return cache[key]


def _per_cell(values: np.ndarray) -> np.ndarray:
    """Node values (nodes, C) as the observation kernel reads them (cells, 2 C): each
    cell's values, then their slopes."""
    return np.ascontiguousarray(np.hstack([values[:-1], np.diff(values, axis=0)]))


def _config_args(cfg: EnvConfig) -> np.ndarray:
    return np.array([cfg.ds_m, cfg.substeps, cfg.ax_scale_mps2, cfg.ay_scale_mps2, cfg.gg_margin_mps2,
                     cfg.lateral_margin_m, cfg.stall_mps, cfg.slow_reference_mps], dtype=float)  # fmt: skip


def _mu_of(envelope: Envelope, mu: np.ndarray | None, n: int) -> np.ndarray:
    return np.full(n, envelope.rider.mu) if mu is None else np.ascontiguousarray(mu, dtype=float)


def advance(road: Road, envelope: Envelope, cfg: EnvConfig, s: np.ndarray, y: np.ndarray, actions: np.ndarray,
            mu: np.ndarray | None, end_m: np.ndarray | None = None) -> dict[str, np.ndarray]:  # fmt: skip
    """One step of N riders at arc lengths s (N,) in states y (N, 4) = (n, χ, v, t) under
    actions (N, 2) in [-1, 1]: clip onto the envelope, RK4 over Δs, rewards, ends
    (:func:`descent_env.kernels.advance_many`). ``end_m``: each rider's finish line
    (default the road's end)."""
    n = len(s)
    if not (y[:, 2] > 0).all():
        raise ValueError(f"envelope: v_mps must be > 0 and finite, got {y[~(y[:, 2] > 0), 2][:3]}")
    end = np.full(n, road.length_m) if end_m is None else np.ascontiguousarray(end_m, dtype=float)
    table, geom = _road_args(road)
    coef, grid, par = envelope.kernel_args
    s, y, actions = (np.ascontiguousarray(a, dtype=float) for a in (s, y, actions))
    y_new, s_new, f = kernels.advance_many(
        s, y, actions, _mu_of(envelope, mu, n), end, table, geom, coef, grid, par, _config_args(cfg)
    )
    out = {"y": y_new, "s": s_new}
    col = {name: f[:, k] for k, name in enumerate(kernels.STEP_FIELDS)}
    out["requested_mps2"], out["applied_mps2"] = f[:, 1:3], f[:, 3:5]
    for name in ("reward", "usage", "reward_time", "reward_penalty"):
        out[name] = col[name]
    for name in ("clipped", "finished", "crashed", "stalled"):
        out[name] = col[name] > 0.5
    return out


def observe(road: Road, envelope: Envelope, cfg: EnvConfig, preview: np.ndarray, s: np.ndarray, y: np.ndarray,
            mu: np.ndarray | None, rngs: list[np.random.Generator] | None, start_m: np.ndarray | None = None,
            end_m: np.ndarray | None = None, map_road: Road | None = None,
            extra: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """Observations (N, 8 + C P) of N riders (see the env card), the preview noise drawn
    from each rider's generator in ``rngs``; ``start_m``/``end_m``:
    each rider's start and finish (default the road's ends) for the progress entry, and
    the preview held at the finish; ``map_road``: the road the preview is read from (a
    survey of ``road`` on its grid; default ``road`` itself); ``extra``: the speed and
    line channels' per-cell table on that grid (:func:`extra_channels`; None: none)."""
    n = len(s)
    table, geom = _road_args(road)
    ptable = table if map_road is None or map_road is road else _road_args(map_road)[0]
    coef, grid, par = envelope.kernel_args
    noise = (  # each rider's from its own generator: a vector env's riders are independent envs
        np.stack([rng.normal(0.0, cfg.preview_noise, 5 * len(preview)) for rng in rngs])
        if cfg.preview_noise > 0 and rngs is not None
        else _NO_NOISE
    )
    start = np.zeros(n) if start_m is None else np.ascontiguousarray(start_m, dtype=float)
    end = np.full(n, road.length_m) if end_m is None else np.ascontiguousarray(end_m, dtype=float)
    s, y = np.ascontiguousarray(s, dtype=float), np.ascontiguousarray(y, dtype=float)
    mu, clamp = _mu_of(envelope, mu, n), end_m is not None
    return kernels.observe_many(s, y, mu, start, end, clamp, preview, table, ptable,
                                _NO_EXTRA if extra is None else extra, geom, coef, grid, par,
                                cfg.gg_margin_mps2, noise, OBS_BOUND, cfg.heading_scale_rad)  # fmt: skip


_NO_NOISE = np.zeros((0, 0))
_NO_EXTRA = np.zeros((0, 2))
