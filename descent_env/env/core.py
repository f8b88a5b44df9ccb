"""The array core of the descent env: one step and one observation of N riders, compiled
(:mod:`descent_env.physics.kernels`), and what they read of a road (its kernel table, the
speed and line preview channels, the line controller's plan), built once per road.

Shared by :class:`~descent_env.env.DescentEnv` (one rider) and
:class:`~descent_env.env.DescentVectorEnv` (N riders): one copy of the step.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import cumulative_trapezoid

from descent_env.env.config import LINE_INSET_M, LINE_MARGIN_MPS2, OBS_BOUND, EnvConfig, scaled_action
from descent_env.envelope.query import Envelope
from descent_env.physics import kernels
from descent_env.planning.line import min_curvature_line
from descent_env.planning.qss import QssProfile, qss_profile
from descent_env.planning.tracking import plan_columns, tracking_accel
from descent_env.road.cache import derived
from descent_env.road.ribbon import Road

_HERE = kernels.ROAD_COLUMNS


def road_args(road: Road) -> tuple[np.ndarray, np.ndarray]:
    """The road as the kernels read it: its per-cell table of ``kernels.ROAD_COLUMNS`` and
    its grid (``kernels.ROAD_FIELDS``), built once per road."""

    def build() -> tuple[np.ndarray, np.ndarray]:
        geom = [road.s_m[0], road.spacing_m, road.s_m.size - 1, float(road.closed)]
        return np.ascontiguousarray(road.cell_table(_HERE)), np.array(geom, dtype=float)

    return derived(road, "kernel table", build)


def qss_speed(road: Road, envelope: Envelope, margin_mps2: float = 0.0) -> np.ndarray:
    """The fastest quasi-steady speed (m/s) along ``road``'s centerline at its grid nodes
    (:func:`descent_env.planning.qss.qss_profile`: lateral limit, then forward and backward
    passes), free at both ends; cached per road, rider and margin (the speed preview's
    source)."""
    return derived(road, ("qss speed", envelope.rider, margin_mps2),
                   lambda: qss_profile(road, envelope, margin_mps2=margin_mps2).v_mps)  # fmt: skip


def qss_time(road: Road, envelope: Envelope, margin_mps2: float = 0.0) -> np.ndarray:
    """τ_qss (s) at ``road``'s grid nodes: the time to each node from the start at
    :func:`qss_speed` (trapezoids of 1/v), the potential of ``EnvConfig.qss_shaping``;
    cached per road, rider and margin."""

    def build() -> np.ndarray:
        return cumulative_trapezoid(1.0 / qss_speed(road, envelope, margin_mps2), road.s_m, initial=0.0)

    return derived(road, ("qss time", envelope.rider, margin_mps2), build)


def road_line(road: Road, inset_m: float) -> np.ndarray:
    """:func:`~descent_env.planning.line.min_curvature_line` of ``road``, cached per inset."""
    return derived(road, ("line", inset_m), lambda: min_curvature_line(road, inset_m))


def line_plan(
    road: Road, envelope: Envelope, cfg: EnvConfig, margin_mps2: float = LINE_MARGIN_MPS2
) -> tuple[QssProfile, np.ndarray]:
    """The line controller's plan on ``road``: the minimum-curvature line (inset
    :data:`LINE_INSET_M` + ``lateral_margin_m``) at its quasi-steady speed from ``v0_mps``
    with ``gg_margin_mps2`` + ``margin_mps2``; (profile, its
    :func:`~descent_env.planning.tracking.plan_columns`), cached per road, rider and options."""
    inset, margin = LINE_INSET_M + cfg.lateral_margin_m, cfg.gg_margin_mps2 + margin_mps2

    def build() -> tuple[QssProfile, np.ndarray]:
        line = road_line(road, inset)
        profile = qss_profile(road, envelope, n_m=line, v0_mps=cfg.v0_mps, margin_mps2=margin)
        return profile, plan_columns(profile)

    return derived(road, ("line plan", envelope.rider, inset, margin, cfg.v0_mps), build)


def residual_plan(road: Road, envelope: Envelope, cfg: EnvConfig) -> tuple[QssProfile, np.ndarray]:
    """The plan of the line controller under the residual action: :func:`line_plan` with
    ``residual_line_margin_mps2``."""
    return line_plan(road, envelope, cfg, cfg.residual_line_margin_mps2)


def _with_base(a: np.ndarray, s_grid: np.ndarray, plan: np.ndarray, s: np.ndarray, y: np.ndarray,
               cfg: EnvConfig) -> np.ndarray:  # fmt: skip
    """The residual env's action: the line controller's (as a share of the action scales),
    plus ``residual_line_scale`` × the agent's."""
    accel = tracking_accel(s_grid, plan, s + 0.5 * cfg.ds_m, y)
    return scaled_action(cfg, accel[:, 0], accel[:, 1]) + cfg.residual_line_scale * a


def extra_channels(road: Road, envelope: Envelope, cfg: EnvConfig) -> np.ndarray:
    """The preview channels beyond the road's five at ``road``'s nodes, scaled as observed
    (nodes, C − 5): the centerline's quasi-steady speed / 20 m/s (``speed_preview``), the
    minimum-curvature line's lateral position (as entry 0) and its quasi-steady speed / 20
    m/s (``line_preview``); cached per road, rider and margins."""
    return _extras(road, envelope, cfg)[0]


def _extras(road: Road, envelope: Envelope, cfg: EnvConfig) -> tuple[np.ndarray, np.ndarray]:
    """:func:`extra_channels` and their per-cell table (:func:`_per_cell`), built once per
    road, rider and margins (the observation reads the table every step)."""
    inset = LINE_INSET_M + cfg.lateral_margin_m

    def build() -> tuple[np.ndarray, np.ndarray]:
        columns = [qss_speed(road, envelope, cfg.gg_margin_mps2) / 20.0] if cfg.speed_preview else []
        if cfg.line_preview:
            n = road_line(road, inset)
            wl, wr = road.width_left_m, road.width_right_m
            v = qss_profile(road, envelope, n_m=n, margin_mps2=cfg.gg_margin_mps2).v_mps
            columns += [(2 * n - (wl - wr)) / (wl + wr), v / 20.0]
        values = np.column_stack(columns) if columns else np.zeros((road.n_points, 0))
        return values, _per_cell(values)

    key = ("preview channels", envelope.rider, cfg.gg_margin_mps2, inset, cfg.speed_preview, cfg.line_preview)
    return derived(road, key, build)


def _per_cell(values: np.ndarray) -> np.ndarray:
    """Node values (nodes, C) as the observation kernel reads them (cells, 2 C): each
    cell's values, then their slopes."""
    return np.ascontiguousarray(np.hstack([values[:-1], np.diff(values, axis=0)]))


def _config_args(cfg: EnvConfig) -> np.ndarray:
    return np.array([cfg.ds_m, cfg.substeps, cfg.ax_scale_mps2, cfg.ay_scale_mps2, cfg.gg_margin_mps2,
                     cfg.lateral_margin_m, cfg.stall_mps, cfg.slow_reference_mps, float(cfg.envelope_action),
                     cfg.forward_scale_mps2], dtype=float)  # fmt: skip


def _mu_of(envelope: Envelope, mu: np.ndarray | None, n: int) -> np.ndarray:
    return np.full(n, envelope.rider.mu) if mu is None else np.ascontiguousarray(mu, dtype=float)


def advance(road: Road, envelope: Envelope, cfg: EnvConfig, s: np.ndarray, y: np.ndarray, actions: np.ndarray,
            mu: np.ndarray | None, end_m: np.ndarray | None = None,
            qss_s: np.ndarray | None = None) -> dict[str, np.ndarray]:  # fmt: skip
    """One step of N riders at arc lengths s (N,) in states y (N, 4) = (n, χ, v, t) under
    actions (N, 2) in [-1, 1]: clip onto the envelope, RK4 over Δs, rewards, ends
    (:func:`descent_env.physics.kernels.advance_many`). ``end_m``: each rider's finish line
    (default the road's end). ``qss_s``: :func:`qss_time` at the road's nodes, the
    potential ``cfg.qss_shaping`` reads (the env's nominal rider; needed with it)."""
    n = len(s)
    if not (y[:, 2] > 0).all():
        raise ValueError(f"envelope: v_mps must be > 0 and finite, got {y[~(y[:, 2] > 0), 2][:3]}")
    end = np.full(n, road.length_m) if end_m is None else np.ascontiguousarray(end_m, dtype=float)
    table, geom = road_args(road)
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
    if cfg.crash_penalty_scale != 1.0:  # the penalty scaled, the time term as it is
        out["reward_penalty"] = cfg.crash_penalty_scale * col["reward_penalty"]
        out["reward"] = col["reward_time"] + out["reward_penalty"]
    for name in ("clipped", "finished", "crashed", "stalled"):
        out[name] = col[name] > 0.5
    out["reward_shaping"] = np.zeros(n)
    if cfg.qss_shaping:  # Φ(s') − Φ(s), Φ = −T_qss to go and 0 once ended (EnvConfig.qss_shaping)
        if qss_s is None:
            raise ValueError("advance: cfg.qss_shaping needs qss_s (qss_time of the road)")
        ended = out["finished"] | out["crashed"] | out["stalled"]
        tau = np.interp(np.where(ended, end, np.minimum(s_new, end)), road.s_m, qss_s)
        out["reward_shaping"] = tau - np.interp(s, road.s_m, qss_s)
        out["reward"] = out["reward"] + out["reward_shaping"]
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
    table, geom = road_args(road)
    ptable = table if map_road is None or map_road is road else road_args(map_road)[0]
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


#: The env's info keys, the same at reset and at every step, each a number (or a bool):
#: what clients that stack infos (TorchRL, gymnasium's vector envs) need.
INFO_KEYS = ("s_m", "n_m", "chi_rad", "v_mps", "t_s", "finished", "crashed", "stalled", "clipped", "usage",
             "requested_ax_mps2", "requested_ay_mps2", "applied_ax_mps2", "applied_ay_mps2", "reward_time",
             "reward_penalty", "reward_shaping", "rider_mu", "rider_mass_kg", "rider_cda_m2",
             "rider_max_power_w")  # fmt: skip
_RIDER_INFO = ("mu", "mass_kg", "cda_m2", "max_power_w")


def info_arrays(
    s: np.ndarray,
    y: np.ndarray,
    out: dict[str, np.ndarray] | None,
    riders: dict,
    live: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """The info of N riders as arrays (N,) by :data:`INFO_KEYS`: the state (s, y), the
    step's outcome ``out`` (of :func:`advance`; None at reset: zeros, False), and the
    riders' parameters (``riders``: mu, mass_kg, cda_m2, max_power_w). Riders not ``live``
    (reset this step) read as at reset."""
    n = len(s)
    live = np.ones(n, dtype=bool) if live is None else live
    info = {"s_m": s.copy(), "n_m": y[:, 0].copy(), "chi_rad": y[:, 1].copy(), "v_mps": y[:, 2].copy(),
            "t_s": y[:, 3].copy()}  # fmt: skip
    step = {k: np.zeros(n, dtype=bool) for k in ("finished", "crashed", "stalled", "clipped")}
    step.update({k: np.zeros(n) for k in ("usage", "reward_time", "reward_penalty", "reward_shaping")})
    step.update({f"{w}_{a}_mps2": np.zeros(n) for w in ("requested", "applied") for a in ("ax", "ay")})
    if out is not None:
        fields = {k: out[k] for k in step if k in out}
        for w in ("requested", "applied"):
            fields[f"{w}_ax_mps2"], fields[f"{w}_ay_mps2"] = out[f"{w}_mps2"][:, 0], out[f"{w}_mps2"][:, 1]
        step = {k: np.where(live, fields[k], step[k]) for k in step}
    info.update(step)
    info.update(
        {f"rider_{k}": np.broadcast_to(np.asarray(riders[k], dtype=float), (n,)).copy() for k in _RIDER_INFO}
    )
    return {k: info[k] for k in INFO_KEYS}
