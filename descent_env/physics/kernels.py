"""Compiled per-point kernels (numba) of the envelope query and the env's step.

The arithmetic is the package's own: the state equations and loads are the ``*_sc`` cores
of :mod:`descent_env.physics.dynamics` and the reduced coordinates :func:`tau_sc` /
:func:`accel_sc` below (plain functions, also used on numpy arrays by
:class:`~descent_env.envelope.Envelope`), compiled here by ``numba.njit``. What is only
here is the per-point control flow that numpy expressed with masks: the spline lookup, the
gauge and the clip of DESIGN §4, one RK4 step over Δs, the observation. Loops over points
replace numpy's temporary arrays, which cost more than the arithmetic for one rider or a
thousand (issue 5: ≥ 20,000 scalar steps/s, ≥ 10⁶ rider-steps/s at N = 1,024).

Arguments are packed arrays, in the orders of the ``*_FIELDS`` tuples, so that the Python
side builds them once per envelope, road and config.
"""

from __future__ import annotations

import math

import numpy as np

from descent_env.physics import dynamics as dyn
from descent_env.physics.kernel_cache import njit
from descent_env.physics.params import GRAVITY_MPS2

TINY = 1e-18
EDGE_TOL = 1e-12  # a gauge this close above 1 is rounding, not outside the envelope
ENVELOPE_FIELDS = ("c_x", "c_y", "mass_kg", "drag_n_per_mps2", "max_power_w", "dbeta_rad")
ROAD_FIELDS = ("s0_m", "spacing_m", "last_index", "closed")
CONFIG_FIELDS = (
    "ds_m",
    "substeps",
    "ax_scale",
    "ay_scale",
    "gg_margin",
    "lateral_margin",
    "stall",
    "slow_ref",
    "envelope_action",
    "ax_forward_scale",
)
STEP_FIELDS = ("reward", "ax_req", "ay_req", "ax", "ay", "clipped", "usage", "reward_time", "reward_penalty",
               "finished", "crashed", "stalled")  # fmt: skip
# road table columns (Road.cell_table of these: values at a cell's start, then their changes)
ROAD_COLUMNS = ("pitch_rad", "bank_rad", "omega_x", "omega_y", "omega_z", "width_left_m", "width_right_m",
                "domega_x", "domega_z")  # fmt: skip
PREVIEW_COLUMNS = (4, 0, 1, 5, 6)  # Ω_z, pitch, bank, w_l, w_r (the env's preview order)
PREVIEW_SCALE = (20.0, 5.0, 5.0, 0.2, 0.2)
REACH_ALPHAS = (-math.pi / 2, math.pi / 2, 0.0, math.pi)  # braking, accelerating, left, right


def tau_sc(ax, ay, v, g_x, g_y, g_z, a_z, mass_kg, drag_k, max_power_w):
    """(τ_x, τ_y, nu, π) of accelerations under loads (DESIGN §4; drag = drag_k v²)."""
    nu = a_z - g_z
    return (ax - g_x + drag_k * v * v / mass_kg) / nu, (ay - g_y) / nu, nu, max_power_w / (mass_kg * v * nu)


def accel_sc(tx, ty, nu, v, g_x, g_y, mass_kg, drag_k):
    """The inverse of :func:`tau_sc`: (a_x, a_y) of (τ_x, τ_y)."""
    return tx * nu + g_x - drag_k * v * v / mass_kg, ty * nu + g_y


_tau = njit(tau_sc)
_accel = njit(accel_sc)
_contact = njit(dyn.contact_sc)
_derivatives = njit(dyn.state_derivatives_sc)
_normal_acceleration = njit(dyn.normal_acceleration_sc)
_gravity = njit(dyn.gravity_driving_sc)


# ---------------------------------------------------------------------- the envelope
@njit
def _spline(beta, mu, coef, mu_grid, dbeta, deriv):
    """ρ(β) (or dρ/dβ) at friction μ: the periodic cubic on β's cell, linear between the
    μ slices (μ within the grid: the caller checks)."""
    n_mu, n_beta = coef.shape[0], coef.shape[1]
    i = np.searchsorted(mu_grid, mu, side="right") - 1
    i = min(max(i, 0), n_mu - 2)
    w = (mu - mu_grid[i]) / (mu_grid[i + 1] - mu_grid[i])
    u = (beta + math.pi) / dbeta
    jf = math.floor(u)
    t = (u - jf) * dbeta
    j = int(jf) % n_beta
    r0, r1 = _piece(coef[i, j], t, deriv), _piece(coef[i + 1, j], t, deriv)
    return r0 + w * (r1 - r0)


@njit
def _piece(c, t, deriv):
    if deriv:
        return c[1] + t * (2 * c[2] + 3 * t * c[3])
    return c[0] + t * (c[1] + t * (c[2] + t * c[3]))


@njit
def _gauge(tx, ty, nu, pi, mu, margin, coef, mu_grid, par):
    """The usage of τ about the interior point c (inf where the road carries no load)."""
    if not nu > 0:
        return math.inf
    dx, dy = tx - par[0], ty - par[1]
    rho = max(_spline(math.atan2(dx, dy), mu, coef, mu_grid, par[5], False) - margin / max(nu, TINY), TINY)
    power = dx / (pi - par[0]) if dx > 0 else 0.0
    return max(math.hypot(dx, dy) / rho, power)


@njit
def _clip(ax, ay, v, gx, gy, gz, az, mu, margin, coef, mu_grid, par):
    """(a_x, a_y, clipped, usage): the request scaled onto the envelope along the ray from
    c where it lies outside; where the road carries no load, the ballistic acceleration."""
    tx, ty, nu, pi = _tau(ax, ay, v, gx, gy, gz, az, par[2], par[3], par[4])
    u = _gauge(tx, ty, nu, pi, mu, margin, coef, mu_grid, par)
    if not u > 1.0 + EDGE_TOL:  # on the edge to rounding (an envelope action's 1) is on it
        return ax, ay, False, u
    if math.isinf(u):
        tx_c = ty_c = 0.0
    else:
        tx_c, ty_c = par[0] + (tx - par[0]) / u, par[1] + (ty - par[1]) / u
    ax_c, ay_c = _accel(tx_c, ty_c, max(nu, 0.0), v, gx, gy, par[2], par[3])
    return ax_c, ay_c, True, 1.0


@njit
def _radius(alpha, v, gx, gy, gz, az, mu, margin, coef, mu_grid, par):
    """Boundary radius in direction α about c: min(ρ_δ(α), (π − c_x) / sin α) · nu."""
    _, _, nu, pi = _tau(0.0, 0.0, v, gx, gy, gz, az, par[2], par[3], par[4])
    if not nu > 0:
        return math.nan
    rho = max(_spline(alpha, mu, coef, mu_grid, par[5], False) - margin / max(nu, TINY), 0.0)
    sa = math.sin(alpha)
    power = (pi - par[0]) / sa if sa > 0 else math.inf
    return min(rho, power) * nu


@njit
def _envelope_request(u_x, u_y, v, gx, gy, gz, az, mu, margin, coef, mu_grid, par):
    """(a_x, a_y) of an envelope-relative action (u_x, u_y) in [-1, 1]²: the square onto
    the envelope about its interior point c, direction α = atan2(u_x, u_y) (the gauge's
    angle: 0 left, π/2 forward), a share max(|u_x|, |u_y|) of the boundary radius there
    (its usage); where the road carries no load, none."""
    share = max(abs(u_x), abs(u_y))
    _, _, nu, _ = _tau(0.0, 0.0, v, gx, gy, gz, az, par[2], par[3], par[4])
    if not nu > 0:
        return 0.0, 0.0
    alpha = math.atan2(u_x, u_y)
    reach = share * _radius(alpha, v, gx, gy, gz, az, mu, margin, coef, mu_grid, par) / nu
    return _accel(
        par[0] + reach * math.sin(alpha), par[1] + reach * math.cos(alpha), nu, v, gx, gy, par[2], par[3]
    )


@njit
def spline_many(beta, mu, coef, mu_grid, dbeta, deriv):
    out = np.empty(beta.size)
    for k in range(beta.size):
        out[k] = _spline(beta[k], mu[k], coef, mu_grid, dbeta, deriv)
    return out


@njit
def gauge_many(tx, ty, nu, pi, mu, margin, coef, mu_grid, par):
    out = np.empty(tx.size)
    for k in range(tx.size):
        out[k] = _gauge(tx[k], ty[k], nu[k], pi[k], mu[k], margin, coef, mu_grid, par)
    return out


@njit
def clip_many(ax, ay, v, gx, gy, gz, az, mu, margin, coef, mu_grid, par):
    out = np.empty((4, ax.size))
    for k in range(ax.size):
        a, b, c, u = _clip(ax[k], ay[k], v[k], gx[k], gy[k], gz[k], az[k], mu[k], margin, coef, mu_grid, par)
        out[0, k], out[1, k], out[2, k], out[3, k] = a, b, c, min(u, 1.0)
    return out


@njit
def radius_many(alpha, v, gx, gy, gz, az, mu, margin, coef, mu_grid, par):
    out = np.empty(alpha.size)
    for k in range(alpha.size):
        out[k] = _radius(alpha[k], v[k], gx[k], gy[k], gz[k], az[k], mu[k], margin, coef, mu_grid, par)
    return out


# ---------------------------------------------------------------------- the road
@njit
def _cell(s, geom):
    """Cell index and weight of s on the road's uniform grid (closed roads wrap)."""
    last = geom[2]
    u = (s - geom[0]) / geom[1]
    u = u % last if geom[3] > 0 else min(max(u, 0.0), last)
    i = min(int(u), int(last) - 1)
    return i, u - i


@njit
def _at(table, i, w, col):
    half = table.shape[1] // 2
    return table[i, col] + w * table[i, half + col]


@njit
def _loads(s, n, chi, v, table, geom):
    """(g_x, g_y, g_z, a_z) of the road at (s, n, χ, v): :meth:`Loads.at`."""
    i, w = _cell(s, geom)
    pitch, bank = _at(table, i, w, 0), _at(table, i, w, 1)
    ox, oy, oz = _at(table, i, w, 2), _at(table, i, w, 3), _at(table, i, w, 4)
    c, sn = math.cos(chi), math.sin(chi)
    rho, ce, se = _contact(n, ox, oz)
    gx, gy, gz = _gravity(
        math.sin(pitch), math.cos(pitch), math.sin(bank), math.cos(bank), c, sn, ce, se, GRAVITY_MPS2
    )
    az = _normal_acceleration(n, c, sn, v, ox, oy, oz, _at(table, i, w, 7), _at(table, i, w, 8), rho)
    return gx, gy, gz, az


@njit
def _rates(s, y, ax, ay, table, geom, out):
    i, w = _cell(s, geom)
    ox, oz = _at(table, i, w, 2), _at(table, i, w, 4)
    rho, ce, se = _contact(y[0], ox, oz)
    c, sn = math.cos(y[1]), math.sin(y[1])
    out[0], out[1], out[2], out[3] = _derivatives(c, sn, y[2], ax, ay, ox, oz, rho, ce, se)


# ---------------------------------------------------------------------- the env's step
@njit
def advance_many(s, y, actions, mu, end, table, geom, coef, mu_grid, par, cfg):
    """One step of N riders (see :func:`descent_env.env.advance`): the new states (N, 4),
    arc lengths (N,) and the STEP_FIELDS (N, 12)."""
    n_riders = s.size
    y_out = np.empty((n_riders, 4))
    s_out = np.empty(n_riders)
    f = np.zeros((n_riders, len(STEP_FIELDS)))
    k1, k2, k3, k4, yt = np.empty(4), np.empty(4), np.empty(4), np.empty(4), np.empty(4)
    substeps = int(cfg[1])
    for r in range(n_riders):
        a0, a1 = min(max(actions[r, 0], -1.0), 1.0), min(max(actions[r, 1], -1.0), 1.0)
        yr = y[r]
        gx, gy, gz, az = _loads(s[r], yr[0], yr[1], yr[2], table, geom)
        if cfg[8] > 0:
            ax_req, ay_req = _envelope_request(
                a0, a1, yr[2], gx, gy, gz, az, mu[r], cfg[4], coef, mu_grid, par
            )
        else:
            ax_req, ay_req = a0 * (cfg[9] if a0 > 0 else cfg[2]), a1 * cfg[3]
        ax, ay, clipped, usage = _clip(
            ax_req, ay_req, yr[2], gx, gy, gz, az, mu[r], cfg[4], coef, mu_grid, par
        )
        ds = min(cfg[0], end[r] - s[r])
        h = ds / substeps
        yn = yr.copy()
        v_low = yr[2]  # the lowest speed RK4 passes through
        for k in range(substeps):  # RK4, controls held
            si = s[r] + k * h
            _rates(si, yn, ax, ay, table, geom, k1)
            for q in range(4):
                yt[q] = yn[q] + h / 2 * k1[q]
            v_low = min(v_low, yt[2])
            _rates(si + h / 2, yt, ax, ay, table, geom, k2)
            for q in range(4):
                yt[q] = yn[q] + h / 2 * k2[q]
            v_low = min(v_low, yt[2])
            _rates(si + h / 2, yt, ax, ay, table, geom, k3)
            for q in range(4):
                yt[q] = yn[q] + h * k3[q]
            v_low = min(v_low, yt[2])
            _rates(si + h, yt, ax, ay, table, geom, k4)
            for q in range(4):
                yn[q] = yn[q] + h / 6 * (k1[q] + 2 * k2[q] + 2 * k3[q] + k4[q])
            v_low = min(v_low, yn[2])
        s_new = s[r] + ds
        # a stall: the speed falls below stall_mps within the step. Braking to a standstill,
        # RK4 passes through v ≈ 0, where the spatial equations divide by v, and returns
        # nonsense (speeds, headings, time running backwards): the rider stops where the step
        # began, the state left as it was. (Time running backwards at speed means
        # 1 − nΩ_z < 0: beyond the bend's centre, off the road.)
        stalled = not (v_low >= cfg[6])  # (NaN too)
        if stalled:
            yn[:] = yr
            s_new = s[r]
        i, w = _cell(s_new, geom)
        wl, wr = _at(table, i, w, 5) - cfg[5], _at(table, i, w, 6) - cfg[5]
        sane = np.isfinite(yn).all() and yn[3] >= yr[3]
        crashed = (not stalled) and (
            (not sane) or yn[0] > wl or yn[0] < -wr or abs(yn[1]) >= math.radians(85)
        )
        finished = (not (crashed or stalled)) and s_new >= end[r] - 1e-9
        if not sane:
            yn[:] = yr
        dt = max(yn[3] - yr[3], 0.0)
        penalty = (end[r] - s_new) / cfg[7] if (crashed or stalled) else 0.0
        y_out[r], s_out[r] = yn, s_new
        fr = f[r]
        fr[0], fr[1], fr[2], fr[3], fr[4] = -dt - penalty, ax_req, ay_req, ax, ay
        fr[5], fr[6], fr[7], fr[8] = clipped, usage if usage < 1.0 else 1.0, -dt, -penalty
        fr[9], fr[10], fr[11] = finished, crashed, stalled
    return y_out, s_out, f


@njit
def observe_many(s, y, mu, start, end, clamp, preview, table, ptable, extra, geom, coef, mu_grid, par, margin,
                 noise, bound, heading_scale):  # fmt: skip
    """Observations (N, 8 + C P) of N riders, float32 (see the env card); the preview read
    from ``ptable`` (the road as the rider's map has it, on the same grid) and, when
    ``extra`` (per cell: E values, then their slopes) has rows, E channels more, read as
    they are (C = 5 + E); noise (N, 5 P) added to the road channels when noise has rows;
    NaN → 0, then clipped to ±bound."""
    n_riders, n_prev = s.size, preview.size
    n_extra = extra.shape[1] // 2 if extra.shape[0] > 0 else 0
    n_obs = 8 + (5 + n_extra) * n_prev
    out = np.empty((n_riders, n_obs), dtype=np.float32)
    obs = np.empty(n_obs)
    for r in range(n_riders):
        n, chi, v = y[r, 0], y[r, 1], y[r, 2]
        i, w = _cell(s[r], geom)
        wl, wr = _at(table, i, w, 5), _at(table, i, w, 6)
        gx, gy, gz, az = _loads(s[r], n, chi, max(v, 0.1), table, geom)
        obs[0] = (2 * n - (wl - wr)) / (wl + wr)
        obs[1], obs[2] = chi / heading_scale, v / 20.0
        for k in range(4):
            obs[3 + k] = _radius(REACH_ALPHAS[k], max(v, 0.1), gx, gy, gz, az, mu[r], margin, coef, mu_grid,
                                 par) / GRAVITY_MPS2  # fmt: skip
        obs[7] = (s[r] - start[r]) / (end[r] - start[r])
        for p in range(n_prev):
            at = s[r] + preview[p]
            if clamp:
                at = min(at, end[r])
            i, w = _cell(at, geom)
            for q in range(5):
                obs[8 + q * n_prev + p] = _at(ptable, i, w, PREVIEW_COLUMNS[q]) * PREVIEW_SCALE[q]
            for e in range(n_extra):
                obs[8 + (5 + e) * n_prev + p] = _at(extra, i, w, e)
        if noise.shape[0] > 0:
            obs[8 : 8 + 5 * n_prev] += noise[r]
        for k in range(obs.size):
            x = obs[k]
            out[r, k] = 0.0 if math.isnan(x) else min(max(x, -bound), bound)
    return out
