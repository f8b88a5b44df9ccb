"""The descent as a Gymnasium task: a thin shell over the shared dynamics and envelope."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import gymnasium as gym
import numpy as np

from descent_env import dynamics as dyn
from descent_env.envelope import Envelope
from descent_env.loads import Loads
from descent_env.params import GRAVITY_MPS2, RiderBike, preset
from descent_env.road import Road
from descent_env.roads import load_road

OBS_BOUND = 10.0
_HERE = ("pitch_rad", "bank_rad", "omega_x", "omega_y", "omega_z", "width_left_m", "width_right_m")
_AHEAD = ("omega_z", "pitch_rad", "bank_rad", "width_left_m", "width_right_m")
_AHEAD_SCALE = np.array([20.0, 5.0, 5.0, 0.2, 0.2])


@dataclass(frozen=True)
class EnvConfig:
    """Everything a :class:`DescentEnv` is built from (SI units)."""

    road: str = "l218-like"
    rider: RiderBike = field(default_factory=lambda: preset("thesis"))
    ds_m: float = 2.0
    substeps: int = 1  # RK4 steps per ds
    v0_mps: float = 10.0
    n0_m: float = 0.0
    random_start: bool = False  # start at a random s (curriculum), at the QSS-safe v0
    preview_m: tuple[float, ...] = tuple(float(d) for d in range(0, 151, 10))
    ax_scale_mps2: float = 8.0  # action 1 → 8 m/s² (the envelope clips)
    ay_scale_mps2: float = 10.0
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


class DescentEnv(gym.Env):
    """Descent-v0: ride a 3D road as fast as possible.

    ## Description
    A rider and bike (point mass with the steady-motion g-g envelope of the thesis) on a
    ribbon road. The state (n, χ, v) follows the spatial state equations of
    ``descent_env.dynamics`` (the same code the OCP uses), integrated with RK4 over a fixed
    Δs while the action is held. The optimum of the same problem is the OCP's
    (``ocp.min_time``): a true optimum to measure learned policies against.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: (a_x, a_y) as fractions of ``ax_scale_mps2`` and
    ``ay_scale_mps2`` (forward and left positive). The request is clipped onto the local
    envelope (``Envelope.clip``: along the ray to its interior point; feasible requests
    are kept). NaN actions raise ``ValueError``.

    ## Observation Space
    ``Box(-10, 10, (8 + 5 P,), float32)``, P preview points:
    0 lateral position 2n/(w_l + w_r) − (w_l − w_r)/(w_l + w_r) (−1 right edge, +1 left);
    1 heading error χ/(π/2); 2 speed v/20 m/s; 3-6 the envelope's reach about its interior
    point in m/s² / g: braking, accelerating, left, right; 7 progress s/L; then at each
    preview distance d (default 0, 10, ..., 150 m): Ω_z·20 m, pitch·5, bank·5, w_l/5 m,
    w_r/5 m. Clipped to ±10.

    ## Rewards
    −Δt (s) per step, so an episode's return is minus its time. Ending early never pays:
    a crash or a stall adds −(distance still to go) / ``slow_reference_mps`` (2 m/s, far
    slower than any finish).

    ## Starting State
    s = 0 (or uniform along the road with ``random_start``), n = n0, χ = 0, v = v0. With
    ``mu_range``, ``mass_range_kg``, ``cda_range_m2``, ``power_range_w`` the rider is drawn
    anew each episode (``info["rider"]``); the envelope's table covers μ 0.2-1.4.

    ## Episode End
    Terminated: the finish line (s = L), a crash (the rider leaves the road, less the
    lateral margin, or turns backwards, |χ| ≥ 85°), a stall (v < ``stall_mps``).
    Truncated: the step cap only (default 4 × L / Δs).

    ## Arguments
    ``gym.make("descent_env/Descent-v0", road=..., rider=..., ...)`` with the fields of
    :class:`EnvConfig` as keyword arguments (``rider`` a ``RiderBike`` or a preset name).

    ## Version History
    v0: first release.
    """

    metadata = {"render_modes": [], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode is not None:
            raise ValueError(f"DescentEnv: render_mode {render_mode!r} is not supported yet")
        if isinstance(kwargs.get("rider"), str):
            kwargs["rider"] = preset(kwargs["rider"])
        if "preview_m" in kwargs:
            kwargs["preview_m"] = tuple(float(d) for d in kwargs["preview_m"])
        self.config = cfg = replace(EnvConfig(), **kwargs)
        self.road: Road = load_road(cfg.road)
        self._base_envelope = Envelope.for_rider(cfg.rider)
        self.envelope = self._base_envelope
        self._check(cfg)
        self.preview = np.asarray(cfg.preview_m, dtype=float)
        n_obs = 8 + 5 * len(self.preview)
        self.observation_space = gym.spaces.Box(-OBS_BOUND, OBS_BOUND, (n_obs,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.max_steps = cfg.max_steps or int(4 * self.road.length_m / cfg.ds_m) + 10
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
        if not (cfg.v0_mps > cfg.stall_mps):
            raise ValueError(f"DescentEnv: v0_mps must exceed stall_mps, got {cfg.v0_mps}")
        if cfg.mu_range is not None and not (0.2 <= min(cfg.mu_range) <= max(cfg.mu_range) <= 1.4):
            raise ValueError(f"DescentEnv: mu_range {cfg.mu_range} must lie within the table's [0.2, 1.4]")

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        cfg = self.config
        s0 = float(self.np_random.uniform(0, 0.8 * self.road.length_m)) if cfg.random_start else 0.0
        self._s = s0
        self._state = np.array([cfg.n0_m, 0.0, cfg.v0_mps, 0.0])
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
        return self._observation(), {"s_m": s0, "t_s": 0.0, "rider": self.envelope.rider.as_dict()}

    def step(self, action):
        a = np.asarray(action, dtype=float).reshape(2)
        if not np.isfinite(a).all():
            raise ValueError(f"DescentEnv.step: action must be finite, got {a.tolist()}")
        a = np.clip(a, -1.0, 1.0)
        cfg, road = self.config, self.road
        n, chi, v, t = self._state
        ax_req, ay_req = a[0] * cfg.ax_scale_mps2, a[1] * cfg.ay_scale_mps2
        loads = self._loads(self._s, n, chi, v)
        ax, ay, clipped = self.envelope.clip(ax_req, ay_req, loads, cfg.gg_margin_mps2)
        ax, ay = float(ax), float(ay)
        usage = float(self.envelope.usage(ax, ay, loads, cfg.gg_margin_mps2))
        ds = min(cfg.ds_m, road.length_m - self._s)
        y = rk4(self._state, self._s, ds, cfg.substeps, ax, ay, road)
        s_new = self._s + ds
        self._steps += 1
        dt = float(y[3] - t)
        n, chi, v = y[0], y[1], y[2]
        wl, wr = road.sample(s_new, ("width_left_m", "width_right_m")) - cfg.lateral_margin_m
        crashed = bool(not np.isfinite(y).all() or n > wl or n < -wr or abs(chi) >= np.deg2rad(85))
        stalled = bool(not crashed and v < cfg.stall_mps)
        finished = bool(not (crashed or stalled) and s_new >= road.length_m - 1e-9)
        penalty = (road.length_m - s_new) / cfg.slow_reference_mps if (crashed or stalled) else 0.0
        if crashed or stalled:
            dt = max(dt, 0.0) if np.isfinite(dt) else 0.0
            y = np.where(np.isfinite(y), y, self._state)
        self._state, self._s = y, s_new
        reward = -dt - penalty
        terminated = crashed or stalled or finished
        truncated = bool(not terminated and self._steps >= self.max_steps)
        info = {
            "requested_mps2": (ax_req, ay_req),
            "applied_mps2": (ax, ay),
            "clipped": bool(clipped),
            "usage": usage,
            "t_s": float(y[3]),
            "s_m": s_new,
            "n_m": float(y[0]),
            "v_mps": float(y[2]),
            "reward_time": -dt,
            "reward_penalty": -penalty,
            "finished": finished,
            "crashed": crashed,
            "stalled": stalled,
        }
        return self._observation(), float(reward), terminated, truncated, info

    # ------------------------------------------------------------------ helpers
    def _loads(self, s: float, n: float, chi: float, v: float) -> Loads:
        pitch, bank, ox, oy, oz, _, _ = self.road.sample(s, _HERE)
        return Loads.on_road(v, pitch, bank, chi, n, ox, oy, oz)

    def _observation(self) -> np.ndarray:
        r, cfg = self.road, self.config
        n, chi, v, _ = self._state
        s = self._s
        pitch, bank, ox, oy, oz, wl, wr = r.sample(s, _HERE)
        loads = Loads.on_road(max(v, 0.1), pitch, bank, chi, n, ox, oy, oz)
        reach = self.envelope.radius(np.array([-np.pi / 2, np.pi / 2, 0.0, np.pi]), loads, cfg.gg_margin_mps2)
        ahead = (r.sample(s + self.preview, _AHEAD) * _AHEAD_SCALE).T.ravel()
        if cfg.preview_noise > 0:
            ahead = ahead + self.np_random.normal(0.0, cfg.preview_noise, ahead.shape)
        head = [
            (2 * n - (wl - wr)) / (wl + wr),
            chi / (np.pi / 2),
            v / 20.0,
            *(reach / GRAVITY_MPS2),
            s / r.length_m,
        ]
        obs = np.concatenate([np.asarray(head, dtype=float), ahead])
        return np.clip(np.nan_to_num(obs), -OBS_BOUND, OBS_BOUND).astype(np.float32)


def rk4(y: np.ndarray, s: float, ds: float, substeps: int, ax: float, ay: float, road: Road) -> np.ndarray:
    """Integrate d(n, χ, v, t)/ds over [s, s + ds] with RK4, controls held."""

    def f(si: float, yi: np.ndarray) -> np.ndarray:
        return np.array(dyn.state_derivatives(yi[0], yi[1], yi[2], ax, ay, road.sample(si, ("omega_z",))[0]))

    h = ds / substeps
    for k in range(substeps):
        si = s + k * h
        k1 = f(si, y)
        k2 = f(si + h / 2, y + h / 2 * k1)
        k3 = f(si + h / 2, y + h / 2 * k2)
        k4 = f(si + h, y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y
