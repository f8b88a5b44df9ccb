"""Quasi-steady-state speed profile along a fixed line: the forward-backward method.

On a line n(s) the heading relative to the road is χ = atan(n' / ρ), the path advances
ds_path = ds ρ / cos χ per metre of road, and riding it at speed v needs the lateral
acceleration a_y = v² κ with κ = cos χ (χ' + Ω_z cos ε − Ω_x sin ε) / ρ (the state
equations, :mod:`descent_env.physics.dynamics`, with the metric ρ and tilt ε at offset n). At
each node the envelope then bounds a_x between the lowest and highest point of the
shape's vertical chord at that a_y (and the power limit),
which gives (1) the highest speed the lateral demand allows, (2) a forward pass at the
largest a_x and (3) a backward pass at the strongest braking. The result is the fastest
quasi-steady speed on that line: a fast estimate, and the OCP's initial guess. A safety
margin δ shrinks the chord by δ on each side (exact for the pure braking and lateral
directions, approximate in between).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from descent_env.envelope.query import Envelope
from descent_env.physics import dynamics as dyn
from descent_env.road.ribbon import MIN_FRAME_STRETCH, Road


@dataclass(frozen=True)
class QssProfile:
    """Speed and accelerations along the line, at the road grid nodes ``s_m``."""

    s_m: np.ndarray
    n_m: np.ndarray
    chi_rad: np.ndarray
    v_mps: np.ndarray
    ax_mps2: np.ndarray
    ay_mps2: np.ndarray
    t_s: np.ndarray
    v_lateral_limit_mps: np.ndarray

    @property
    def time_s(self) -> float:
        return float(self.t_s[-1])


def line_geometry(road: Road, s: np.ndarray, n: np.ndarray) -> dict[str, np.ndarray]:
    """χ, the path's lateral curvature κ (a_y = v² κ), ds_path/ds, a_z/v² and gravity in D
    on the line n(s), from the state equations (:mod:`descent_env.physics.dynamics`)."""
    pitch, bank, ox, oy, oz, dox, doz = dyn.road_point(road, s)
    folded = 1 - n * oz <= MIN_FRAME_STRETCH
    if folded.any():
        i = int(np.argmax(folded))
        raise ValueError(f"line: n = {n[i]:.2f} m at s = {s[i]:.1f} m lies beyond the centre of curvature")
    rho, ce, se = dyn.contact_sc(n, ox, oz)
    chi = np.arctan(np.gradient(n, s) / rho)  # dn/ds = ρ tan χ
    c, sn = np.cos(chi), np.sin(chi)
    # a_y from the χ equation: a_y = v ṡ (χ' − dχ/ds|_(a_y = 0)), ṡ = v cos χ / ρ
    chi_free = dyn.state_derivatives_sc(c, sn, 1.0, 0.0, 0.0, ox, oz, rho, ce, se)[1]
    kappa = c / rho * (np.gradient(chi, s) - chi_free)
    sp, cp, sb, cb = np.sin(pitch), np.cos(pitch), np.sin(bank), np.cos(bank)
    gx, gy, gz = dyn.gravity_driving_sc(sp, cp, sb, cb, c, sn, ce, se)
    zeta = dyn.normal_acceleration_sc(n, c, sn, 1.0, ox, oy, oz, dox, doz, rho)  # a_z is v² times this
    return {"chi": chi, "kappa": kappa, "path_per_s": rho / c, "az_per_v2": zeta, "g": (gx, gy, gz)}


def qss_profile(
    road: Road,
    envelope: Envelope,
    s_m: np.ndarray | None = None,
    n_m: np.ndarray | None = None,
    v0_mps: float | None = None,
    margin_mps2: float = 0.0,
    v_max_mps: float = 40.0,
) -> QssProfile:
    """The fastest quasi-steady speed on the line n(s) (default the centerline) over the
    nodes ``s_m`` (default the road grid), from ``v0_mps`` (default: as fast as allowed)."""
    s = road.s_m if s_m is None else np.asarray(s_m, dtype=float)
    n = np.zeros_like(s) if n_m is None else np.asarray(n_m, dtype=float)
    geo = line_geometry(road, s, n)
    gx, gy, gz = geo["g"]
    rider = envelope.rider
    m, k_drag, power = (
        rider.mass_kg,
        0.5 * rider.air_density_kgpm3 * rider.cda_m2 / rider.mass_kg,
        rider.max_power_w,
    )
    ty_grid, lo_grid, hi_grid = envelope.chord()
    ty_min, ty_max = float(ty_grid[0]), float(ty_grid[-1])

    def feasible(v: np.ndarray) -> np.ndarray:
        """Where some a_x meets the lateral demand at speed v (the chord at its τ_y, shrunk by
        the margin, reaches below the power limit)."""
        nu = v**2 * geo["az_per_v2"] - gz
        shrink = margin_mps2 / np.maximum(nu, 1e-9)
        ty = (v**2 * geo["kappa"] - gy) / np.maximum(nu, 1e-9)
        ok = (nu > 0) & (ty >= ty_min + shrink) & (ty <= ty_max - shrink)
        lo = np.interp(ty, ty_grid, lo_grid) + shrink
        hi = np.minimum(np.interp(ty, ty_grid, hi_grid) - shrink, power / (m * v * np.maximum(nu, 1e-9)))
        return ok & (lo <= hi)

    # (1) the lateral limit: bisection on v at every node at once
    lo_v, hi_v = np.full(len(s), 0.1), np.full(len(s), v_max_mps)
    top_ok = feasible(hi_v)
    for _ in range(40):
        mid = 0.5 * (lo_v + hi_v)
        ok = feasible(mid)
        lo_v, hi_v = np.where(ok, mid, lo_v), np.where(ok, hi_v, mid)
    v_lat = np.where(top_ok, v_max_mps, lo_v)

    # (2) forward at the largest a_x, (3) backward at the strongest braking: sequential,
    # so in plain Python floats (a numpy call per node would cost 20x more)
    zeta, kappa = geo["az_per_v2"].tolist(), geo["kappa"].tolist()
    gxl, gyl, gzl = (np.broadcast_to(g, s.shape).tolist() for g in (gx, gy, gz))
    lo_l, hi_l = lo_grid.tolist(), hi_grid.tolist()
    dty = (ty_max - ty_min) / (len(ty_grid) - 1)

    def ax_limit(v: float, k: int, upper: bool) -> float:  # a_x's bound at one node, in floats
        nu = v * v * zeta[k] - gzl[k]
        if nu <= 0:
            return 0.0
        shrink = margin_mps2 / nu
        ty = (v * v * kappa[k] - gyl[k]) / nu
        u = (ty - ty_min) / dty
        if not (0.0 <= u < len(lo_l) - 1) or ty < ty_min + shrink or ty > ty_max - shrink:
            return 0.0  # the lateral demand is already infeasible: hold the speed
        i = int(u)
        w = u - i
        lo = lo_l[i] + w * (lo_l[i + 1] - lo_l[i]) + shrink
        hi = min(hi_l[i] + w * (hi_l[i + 1] - hi_l[i]) - shrink, power / (m * v * nu))
        if lo > hi:
            return 0.0
        return nu * (hi if upper else lo) + gxl[k] - k_drag * v * v

    ds_path = np.diff(s) * 0.5 * (geo["path_per_s"][1:] + geo["path_per_s"][:-1])
    dsp = ds_path.tolist()
    v = v_lat.tolist()
    if v0_mps is not None:
        v[0] = min(float(v0_mps), v[0])
    for k in range(len(s) - 1):
        v[k + 1] = min(v[k + 1], math.sqrt(max(v[k] ** 2 + 2 * ax_limit(v[k], k, True) * dsp[k], 0.01)))
    for k in range(len(s) - 1, 0, -1):
        v[k - 1] = min(v[k - 1], math.sqrt(max(v[k] ** 2 - 2 * ax_limit(v[k], k, False) * dsp[k - 1], 0.01)))
    v = np.asarray(v)
    ax = np.empty_like(v)
    ax[:-1] = (v[1:] ** 2 - v[:-1] ** 2) / (2 * ds_path)
    ax[-1] = ax[-2]
    dt = 2 * ds_path / (v[1:] + v[:-1])
    return QssProfile(
        s_m=s,
        n_m=n,
        chi_rad=geo["chi"],
        v_mps=v,
        ax_mps2=ax,
        ay_mps2=v**2 * geo["kappa"],
        t_s=np.concatenate([[0.0], np.cumsum(dt)]),
        v_lateral_limit_mps=v_lat,
    )
