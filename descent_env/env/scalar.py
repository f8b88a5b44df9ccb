"""The descent as a Gymnasium task, one rider: a thin shell over the array core."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np

from descent_env.env import episodes
from descent_env.env.config import OBS_BOUND, EnvConfig, preview_channels, step_cap
from descent_env.env.core import (
    _extras,
    _with_base,
    advance,
    info_arrays,
    observe,
    qss_speed,
    qss_time,
    residual_plan,
)
from descent_env.envelope.query import Envelope
from descent_env.road.bundled import load_road
from descent_env.road.ribbon import Road
from descent_env.road.survey import surveyed_road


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
    ``ay_scale_mps2`` (forward and left positive; a forward a_x of ``ax_forward_scale_mps2``,
    by default ``ax_scale_mps2``). The request is clipped onto the local envelope
    (``Envelope.clip``: along the ray to its interior point; feasible requests are kept: a
    forward request beyond the power limit shrinks the lateral part with it). NaN actions
    raise ``ValueError``. With ``residual_line_scale`` = c > 0 the
    action corrects a planner's (residual RL): the request is the line controller's
    (:class:`~descent_env.heuristic.LineController`, its plan :func:`line_plan` on the map,
    tracked by :func:`~descent_env.tracking.tracking_accel`) plus c × the action, in the
    same units, clipped to ±1 of the scales; a zero action rides as the line controller
    (its g-g margin ``residual_line_margin_mps2``, default :data:`LINE_MARGIN_MPS2`).
    With ``envelope_action`` the action is a share of the envelope instead: the square
    onto the envelope about its interior point at the step's start (direction
    atan2(a_x, a_y), 0 left and π/2 forward; usage max(|a_x|, |a_y|)), so every action is
    feasible, none is clipped, and the box's edge is the envelope's (not with the residual).

    ## Observation Space
    ``Box(-10, 10, (8 + C P,), float32)``, P preview points of C channels (5; 6 with
    ``speed_preview``; 2 more with ``line_preview``):
    0 lateral position 2n/(w_l + w_r) − (w_l − w_r)/(w_l + w_r) (−1 right edge, +1 left);
    1 heading error χ/``heading_scale_rad`` (default π/2); 2 speed v/20 m/s; 3-6 the
    envelope's reach about its interior point in m/s² / g: braking, accelerating, left,
    right; 7 progress s/L; then at each preview distance d (default 0, 10, ..., 150 m):
    Ω_z·20 m, pitch·5, bank·5, w_l/5 m, w_r/5 m; with ``speed_preview`` then, at each d,
    the fastest quasi-steady speed along the map's centerline / 20 m/s
    (:func:`descent_env.planning.qss.qss_profile`, the configured rider and ``gg_margin_mps2``:
    where the envelope lets one ride the centerline, braking in time for what lies ahead;
    held at the finish); with ``line_preview`` then, at each d, the map's minimum-curvature
    line (:func:`descent_env.planning.line.min_curvature_line`, :data:`LINE_INSET_M` plus
    ``lateral_margin_m`` inside the edges) as a lateral position scaled like entry 0, and
    the quasi-steady speed along that line / 20 m/s. Clipped to ±10. Noisy road data: with
    ``survey_noise_m`` > 0 the preview is read from a GPS survey of the road
    (:func:`descent_env.road.survey.surveyed_road`, seeded by ``survey_seed``;
    ``env.map_road``) while the rider rides, and entries 0-7 describe, the true road. With
    ``procedural`` a ``survey_share`` of the roads (default all; a pool's named roads too)
    is seen each through its own survey, drawn from ``survey_seed`` and the road's pool
    index (the same survey on every visit) or a fresh road's seed; a survey that folds (a
    bend tighter than the lane is wide, :attr:`Road.folds`) is drawn again, up to 10 times,
    then the road is its own map (with a warning). ``survey_share`` is for procedural roads
    only. ``preview_noise`` adds white noise on the scaled road preview instead.

    ## Rewards
    −Δt (s) per step, so an episode's return is minus its time. Ending early never pays:
    a crash or a stall adds −(distance still to go) / ``slow_reference_mps`` (2 m/s, far
    slower than any finish), times ``crash_penalty_scale`` (default 1). Below
    ``slow_reference_mps`` / (the ride's mean speed), about 0.12 on l218-like, a crash
    costs less than riding on and ending early pays: at 0.01 PPO learned to crash at once
    (docs/BENCHMARK.md, where 0.25 did no harm).
    With ``qss_shaping`` (for training) each step adds the centerline's quasi-steady time
    over it, τ_qss(s') − τ_qss(s), and the step that ends an episode the quasi-steady time
    still to go (potential-based shaping, Ng, Harada & Russell 1999, undiscounted: every
    episode that ends — a finish, a crash, a stall — has its return grown by its start's
    quasi-steady time to the finish, so the same policies are fastest; the steps being
    fixed in space, a discounted learner's objective differs only in an ending's lump,
    which comes discounted): a riding step then costs the time it loses against that speed.
    ``info["reward_time"]``, ``info["reward_penalty"]`` and ``info["reward_shaping"]`` hold
    the three parts.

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
    anew each episode (``info["rider_mu"]``, ...); the envelope's table covers μ 0.2-1.4.

    ## Episode End
    Terminated: the finish line (s = L), a crash (the rider leaves the road, less the
    lateral margin, or turns backwards, |χ| ≥ 85°), a stall (v falls below ``stall_mps``
    within the step: the rider stops there, the state as the step began).
    Truncated: the step cap only (default 4 × L / Δs). A step after either, before
    ``reset()``, raises ``gymnasium.error.ResetNeeded``.

    ## Info
    The same flat keys at reset and every step, each a float or a bool
    (:data:`~descent_env.env.core.INFO_KEYS`): the state ``s_m, n_m, chi_rad, v_mps, t_s``;
    how the step ended ``finished, crashed, stalled``; the envelope ``clipped, usage``;
    the request and what the envelope applied, ``requested_ax_mps2`` ... ``applied_ay_mps2``;
    the reward's parts; the episode's rider ``rider_mu, rider_mass_kg, rider_cda_m2,
    rider_max_power_w``. No key is named ``reward``.

    ## Arguments
    ``gym.make("descent_env/Descent-v0", road=..., rider=..., ...)`` with the fields of
    :class:`EnvConfig` as keyword arguments (``rider`` a ``RiderBike`` or a preset name).

    ## Rendering
    ``render_mode="rgb_array"``: ``render()`` returns a 640x480 RGB plan view (road edges,
    the rider and its trail, speed and time); ``"human"`` draws it in a matplotlib window.
    A frame per step: the instance's ``metadata["render_fps"]`` is set to the steps per
    second of a ride at the road's quasi-steady centerline speed, L / (Δs T_qss), so that
    a video (``RecordVideo``) plays about as long as the ride.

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
        self.config = cfg = replace(EnvConfig(), **kwargs)
        self.road: Road = episodes.procedural(0, cfg, pooled=False) if cfg.procedural else load_road(cfg.road)
        if cfg.road_pool and not (cfg.procedural and cfg.procedural_pool):
            raise ValueError(
                "DescentEnv: road_pool joins a procedural pool (procedural=True, procedural_pool=K)"
            )
        self._named_pool = [load_road(name) for name in cfg.road_pool]
        # (a procedural road's map is drawn with it, at reset)
        self.map_road: Road = (
            self.road
            if cfg.procedural
            else surveyed_road(self.road, cfg.survey_noise_m, seed=cfg.survey_seed)
        )
        self._pool_maps: dict[int, Road] = {}  # each pool road's map, built once
        self.base_envelope = Envelope.for_rider(cfg.rider)
        self.envelope = self.base_envelope
        self._check(cfg)
        self.preview = np.asarray(cfg.preview_m, dtype=float)
        n_obs = 8 + preview_channels(cfg) * len(self.preview)
        self.observation_space = gym.spaces.Box(-OBS_BOUND, OBS_BOUND, (n_obs,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.max_steps = step_cap(cfg, self.road.length_m)
        if render_mode is not None:  # a frame per step, played at the pace of a ride
            v = qss_speed(self.road, self.base_envelope, cfg.gg_margin_mps2)
            t_ride = float(np.sum(np.diff(self.road.s_m) * 2.0 / (v[1:] + v[:-1])))
            fps = self.road.length_m / (cfg.ds_m * t_ride)
            self.metadata = {**self.metadata, "render_fps": max(1, int(round(fps)))}
        self._state = np.zeros(4)  # n, χ, v, t
        self._s = 0.0
        self._steps = 0
        self._ended: str | None = "no episode has begun"  # why step() needs a reset first

    # ------------------------------------------------------------------ the rider's state
    @property
    def s_m(self) -> float:
        """Arc length along the road (m)."""
        return self._s

    @property
    def state(self) -> np.ndarray:
        """The rider's state (n, χ, v, t) in m, rad, m/s, s (a copy)."""
        return self._state.copy()

    def _check(self, cfg: EnvConfig) -> None:
        """What the config can only be checked against: the road (its fields are checked
        where they enter, :class:`EnvConfig`)."""
        road = self.road
        if max(cfg.preview_m, default=0.0) > road.length_m:
            raise ValueError(
                f"DescentEnv: preview {max(cfg.preview_m)} m is longer than the road ({road.length_m:.0f} m)"
            )
        if (road.width_m <= 2 * cfg.lateral_margin_m).any():
            raise ValueError(
                f"DescentEnv: lateral margins 2 x {cfg.lateral_margin_m} m are wider than the road"
            )
        self.base_envelope.check_margin(cfg.gg_margin_mps2, "DescentEnv")
        wl, wr = road.width_left_m[0] - cfg.lateral_margin_m, road.width_right_m[0] - cfg.lateral_margin_m
        if not -wr <= cfg.n0_m <= wl:
            raise ValueError(
                f"DescentEnv: n0_m {cfg.n0_m} lies off the road at the start [{-wr:.2f}, {wl:.2f}] m"
            )

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        cfg = self.config
        if cfg.procedural:
            if cfg.procedural_pool:
                k = episodes.draw_pool_road(self.np_random, cfg, self._named_pool)
                named = k >= cfg.procedural_pool
                pooled = self._named_pool[k - cfg.procedural_pool] if named else None
                self.road = pooled or episodes.procedural(k, cfg, pooled=True)
                if k not in self._pool_maps:
                    self._pool_maps[k] = episodes.pool_map(self.road, k, cfg)
                self.map_road = self._pool_maps[k]
            else:
                k = int(self.np_random.integers(2**31))
                self.road = episodes.procedural(k, cfg, pooled=False)
                self.map_road = episodes.pool_map(self.road, k, cfg)
            self.max_steps = step_cap(cfg, self.road.length_m)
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
            self.envelope = self.base_envelope.with_rider(replace(cfg.rider, **draws))
        v0 = cfg.v0_mps
        if cfg.random_start:
            v0 = episodes.safe_start(self.road, self.base_envelope, cfg, s0, self.envelope.rider.mu)
        self._state = np.array([cfg.n0_m, 0.0, v0, 0.0])
        self._ended = None
        self._trail = [self.road.world(s0, cfg.n0_m)[:2]]
        if self.render_mode == "human":
            self.render()
        return self._observation(), self._info(None)

    def step(self, action):
        if self._ended is not None:
            raise gym.error.ResetNeeded(f"DescentEnv.step: {self._ended}; call reset() first")
        a = np.asarray(action, dtype=float)
        if a.size != 2:
            raise ValueError(f"DescentEnv.step: action must hold 2 numbers (a_x, a_y), got shape {a.shape}")
        a = a.reshape(1, 2)
        if not np.isfinite(a).all():
            raise ValueError(f"DescentEnv.step: action must be finite, got {a.ravel().tolist()}")
        if self.config.residual_line_scale > 0:
            profile, plan = residual_plan(self.map_road, self.base_envelope, self.config)
            a = _with_base(a, profile.s_m, plan, np.array([self._s]), self._state[None, :], self.config)
        cfg = self.config
        potential = qss_time(self.road, self.base_envelope, cfg.gg_margin_mps2) if cfg.qss_shaping else None
        s, y = np.array([self._s]), self._state[None, :]
        out = advance(self.road, self.envelope, cfg, s, y, a, None, qss_s=potential)
        self._state, self._s = out["y"][0], float(out["s"][0])
        self._steps += 1
        terminated = bool(out["crashed"][0] or out["stalled"][0] or out["finished"][0])
        truncated = bool(not terminated and self._steps >= self.max_steps)
        if terminated or truncated:
            why = (
                next(k for k in ("crashed", "stalled", "finished") if out[k][0])
                if terminated
                else "truncated"
            )
            self._ended = f"the episode ended ({why} at s = {self._s:.1f} m)"
        info = self._info(out)
        if self.render_mode is not None:
            self._trail.append(self.road.world(self._s, self._state[0])[:2])
            if self.render_mode == "human":
                self.render()
        return self._observation(), float(out["reward"][0]), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """``rgb_array``: an (H, W, 3) uint8 plan view; ``human``: draws it in a window."""
        if self.render_mode is None:
            return None
        if self._view is None or self._view.road is not self.road:  # (a new procedural road)
            from descent_env.env.render import EnvView

            self.close()
            self._view = EnvView(self.road, human=self.render_mode == "human")
        trail = np.array(self._trail) if self._trail else self.road.world(self._s, self._state[0])[None, :2]
        return self._view.draw(trail, float(self._state[2]), float(self._state[3]))

    def close(self) -> None:
        if self._view is not None:
            self._view.close()
            self._view = None

    def __getstate__(self) -> dict:
        """Pickled and deep-copied without the figure (rebuilt at the next render)."""
        return {**self.__dict__, "_view": None}

    # ------------------------------------------------------------------ helpers
    def _info(self, out: dict[str, np.ndarray] | None) -> dict[str, float | bool]:
        """The flat info (:data:`~descent_env.env.core.INFO_KEYS`) of the rider now."""
        rider = self.envelope.rider
        riders = {
            "mu": rider.mu,
            "mass_kg": rider.mass_kg,
            "cda_m2": rider.cda_m2,
            "max_power_w": rider.max_power_w,
        }
        arrays = info_arrays(np.array([self._s]), self._state[None, :], out, riders)
        return {k: v[0].item() for k, v in arrays.items()}

    def _observation(self) -> np.ndarray:
        return observe(self.road, self.envelope, self.config, self.preview, np.array([self._s]),
                       self._state[None, :], None, [self.np_random], map_road=self.map_road,
                       extra=self._extra_table())[0]  # fmt: skip

    def _extra_table(self) -> np.ndarray | None:
        """The table of the current map's speed and line channels (None without them)."""
        cfg = self.config
        if preview_channels(cfg) == 5:
            return None
        return _extras(self.map_road, self.base_envelope, cfg)[1]

    def _plan_table(self) -> np.ndarray | None:
        """The line controller's plan on the current map (None without the residual)."""
        if not self.config.residual_line_scale > 0:
            return None
        return residual_plan(self.map_road, self.base_envelope, self.config)[1]
