"""Fit a smooth ribbon (DESIGN §2) through measured centerline points.

The centerline x(u), y(u), z(u) over the input's chord length u is a penalised
least-squares fit: cubic smoothing splines minimising
``Σ w_i |p_i − p(u_i)|² + λ ∫ |p''(u)|² du`` with w_i the local point spacing, so the data
term approximates an integral and λ has a physical meaning. In the Fourier domain the fit
is the low-pass filter H(k) = 1 / (1 + λ k⁴): a wavelength L is kept with gain
1 / (1 + (L_c / L)⁴) for λ = (L_c / 2π)⁴, so ``L_c`` (the ``*_m`` fields of
:class:`Smoothing`) is the wavelength halved by the fit. Penalising p'' is penalising
curvature, the regularisation of Perantoni & Limebeer's ribbon fit, but linear and solved
in O(n). The Euler angles and their rates follow analytically from the spline's first and
second derivatives, resampled on a uniform grid of true arc length, so the road's angles
integrate back to its own centerline.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline, make_smoothing_spline

from descent_env.errors import RoadDataError
from descent_env.geometry import project_to_polyline
from descent_env.road import Road, RoadSegment, SmoothingReport, tangent_vector

MIN_FIT_POINTS = 5  # make_smoothing_spline's minimum


@dataclass(frozen=True)
class Smoothing:
    """Half-gain wavelengths (m) of the fits; 0 interpolates (no smoothing)."""

    horizontal_m: float = 15.0
    vertical_m: float = 60.0
    bank_m: float = 30.0
    width_m: float = 20.0

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"Smoothing.{name} must be a finite length >= 0, got {value}")


def check_points(xyz: np.ndarray, where: str, closed: bool = False) -> np.ndarray:
    """Validate raw centerline points (n, 3): finite, at least two, no repeated point.

    A closed loop whose last point repeats its first has that last point dropped.
    """
    xyz = np.asarray(xyz, dtype=float)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise RoadDataError(where, "points", f"expected an (n, 3) array, got shape {xyz.shape}")
    if len(xyz) == 0:
        raise RoadDataError(where, "points", "no points (empty file?)")
    bad = ~np.isfinite(xyz).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise RoadDataError(where, "points", f"non-finite coordinate {xyz[i].tolist()} at point {i}")
    if closed and len(xyz) > 2 and np.linalg.norm(xyz[-1] - xyz[0]) < 1e-6:
        xyz = xyz[:-1]
    if len(xyz) < 2:
        raise RoadDataError(where, "points", f"{len(xyz)} point(s); a road needs at least 2")
    step = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
    if (step < 1e-6).any():
        i = int(np.argmax(step < 1e-6))
        raise RoadDataError(
            where, "points", f"duplicate consecutive points {i} and {i + 1} at {xyz[i].tolist()}"
        )
    return xyz


def fit_ribbon(
    xyz: np.ndarray,
    *,
    name: str,
    source: str,
    closed: bool = False,
    bank_rad: np.ndarray | None = None,
    width_left_m: np.ndarray | float = 1.5,
    width_right_m: np.ndarray | float = 1.5,
    smoothing: Smoothing = Smoothing(),
    spacing_m: float = 1.0,
    notes: Sequence[str] = (),
    segments: Sequence[RoadSegment] = (),
) -> Road:
    """Fit a :class:`Road` through centerline points ``xyz`` (n, 3) in metres.

    ``bank_rad``, ``width_left_m`` and ``width_right_m`` are per input point (or scalars
    for widths); they are smoothed with their own wavelengths. The road grid is uniform in
    arc length with the spacing closest to ``spacing_m``.
    """
    if not (np.isfinite(spacing_m) and spacing_m > 0):
        raise RoadDataError(source, "spacing_m", f"must be > 0, got {spacing_m}")
    xyz = check_points(xyz, source, closed)
    n_in = len(xyz)
    per_point = {
        "bank": np.zeros(n_in) if bank_rad is None else _per_point(bank_rad, n_in, source, "bank"),
        "wl": _per_point(width_left_m, n_in, source, "width_left_m"),
        "wr": _per_point(width_right_m, n_in, source, "width_right_m"),
    }
    for key, field in (("wl", "width_left_m"), ("wr", "width_right_m")):
        w = per_point[key]
        if (w < 0).any():
            i = int(np.argmin(w))
            raise RoadDataError(source, field, f"negative width {w[i]} at point {i}")

    # chord-length parameter; a closed loop is padded with its own ends so the fit wraps
    chord = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
    u = np.concatenate([[0.0], np.cumsum(chord)])
    if closed:
        perimeter = u[-1] + np.linalg.norm(xyz[0] - xyz[-1])
        pad = _pad_count(u, perimeter, smoothing)
        idx = np.arange(-pad, n_in + pad + 1)
        lap = np.floor_divide(idx, n_in)
        idx = np.mod(idx, n_in)
        u_fit = u[idx] + lap * perimeter
        data = {k: v[idx] for k, v in per_point.items()}
        xyz_fit = xyz[idx]
        u_lo, u_hi = 0.0, perimeter
    else:
        u_fit, data, xyz_fit = u, per_point, xyz
        u_lo, u_hi = 0.0, u[-1]
    if len(u_fit) < MIN_FIT_POINTS:  # a few points of a straight or polygon: densify
        u_new = np.linspace(u_fit[0], u_fit[-1], MIN_FIT_POINTS)
        xyz_fit = np.stack([np.interp(u_new, u_fit, xyz_fit[:, j]) for j in range(3)], axis=1)
        data = {k: np.interp(u_new, u_fit, v) for k, v in data.items()}
        u_fit = u_new

    weight = _spacing_weights(u_fit)
    f_xy = _smooth(u_fit, xyz_fit[:, :2], weight, smoothing.horizontal_m)
    f_z = _smooth(u_fit, xyz_fit[:, 2], weight, smoothing.vertical_m)
    f_bank = _smooth(u_fit, data["bank"], weight, smoothing.bank_m)
    f_wl = _smooth(u_fit, data["wl"], weight, smoothing.width_m)
    f_wr = _smooth(u_fit, data["wr"], weight, smoothing.width_m)

    # true arc length of the fitted curve, then a uniform grid in it
    m = max(int(np.ceil((u_hi - u_lo) / (spacing_m / 8))), 16) + 1
    u_fine = np.linspace(u_lo, u_hi, m)
    speed_fine = np.linalg.norm(_derivative(f_xy, f_z, u_fine, 1), axis=1)
    s_fine = np.concatenate([[0.0], np.cumsum(0.5 * (speed_fine[1:] + speed_fine[:-1]) * np.diff(u_fine))])
    length = s_fine[-1]
    if length <= 0:
        raise RoadDataError(source, "points", "the points span no length")
    n_grid = max(int(round(length / spacing_m)) + 1, 2)
    s = np.linspace(0.0, length, n_grid)
    uk = np.interp(s, s_fine, u_fine)

    q = _derivative(f_xy, f_z, uk, 1)
    q2 = _derivative(f_xy, f_z, uk, 2)
    speed = np.linalg.norm(q, axis=1)
    h2 = q[:, 0] ** 2 + q[:, 1] ** 2
    h = np.sqrt(h2)
    heading = np.unwrap(np.arctan2(q[:, 1], q[:, 0]))
    pitch = np.arctan2(-q[:, 2], h)  # positive downhill
    dheading = (q[:, 0] * q2[:, 1] - q[:, 1] * q2[:, 0]) / h2 / speed
    dh = (q[:, 0] * q2[:, 0] + q[:, 1] * q2[:, 1]) / h
    dpitch = (-q2[:, 2] * h + q[:, 2] * dh) / (h2 + q[:, 2] ** 2) / speed

    pos = np.column_stack([f_xy(uk), f_z(uk)])
    _, _, dist = project_to_polyline(xyz, pos)
    _, _, plan = project_to_polyline(xyz[:, :2], pos[:, :2])
    report = SmoothingReport(
        rms_m=float(np.sqrt(np.mean(dist**2))),
        max_m=float(dist.max()),
        rms_plan_m=float(np.sqrt(np.mean(plan**2))),
        max_plan_m=float(plan.max()),
        n_input=n_in,
        method=(
            "cubic smoothing spline, half-gain wavelengths "
            f"{smoothing.horizontal_m:g} m (plan), {smoothing.vertical_m:g} m (elevation), "
            f"{smoothing.bank_m:g} m (bank)"
        ),
    )
    return Road(
        name=name,
        s_m=s,
        x_m=pos[:, 0],
        y_m=pos[:, 1],
        z_m=pos[:, 2],
        heading_rad=heading,
        pitch_rad=pitch,
        bank_rad=f_bank(uk),
        dheading_radpm=dheading,
        dpitch_radpm=dpitch,
        dbank_radpm=f_bank.derivative(1)(uk) / speed,
        width_left_m=np.maximum(f_wl(uk), 0.0),
        width_right_m=np.maximum(f_wr(uk), 0.0),
        closed=closed,
        smoothing=report,
        source=source,
        notes=tuple(notes),
        segments=tuple(segments),
    )


def bank_from_bounds(left: np.ndarray, right: np.ndarray, heading: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """Bank angle of the line right → left bound, in the plane normal to the tangent.

    l = R·e_y has l_z = cos ϑ sin γ, so γ = asin(l_z / cos ϑ) with l the unit component of
    (left − right) normal to the tangent t.
    """
    d = left - right
    t = tangent_vector(heading, pitch)
    d = d - np.sum(d * t, axis=1, keepdims=True) * t
    lz = d[:, 2] / np.linalg.norm(d, axis=1)
    return np.arcsin(np.clip(lz / np.cos(pitch), -1.0, 1.0))


def _per_point(value: np.ndarray | float, n: int, where: str, field: str) -> np.ndarray:
    a = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy() if np.ndim(value) == 0 else np.asarray(value, dtype=float)
    if a.shape != (n,):
        raise RoadDataError(where, field, f"has {a.size} values for {n} points")
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.argmax(bad))
        raise RoadDataError(where, field, f"non-finite value {a[i]} at point {i}")
    return a


def _pad_count(u: np.ndarray, perimeter: float, smoothing: Smoothing) -> int:
    """Points to wrap around each end of a closed loop: 4 of the longest wavelengths."""
    reach = min(4 * max(vars(smoothing).values()) + 20.0, 0.5 * perimeter)
    return int(np.searchsorted(u, reach)) + 2


def _spacing_weights(u: np.ndarray) -> np.ndarray:
    du = np.diff(u)
    return np.concatenate([[du[0]], du[:-1] + du[1:], [du[-1]]]) / 2


def _smooth(u: np.ndarray, y: np.ndarray, w: np.ndarray, wavelength_m: float) -> BSpline:
    lam = (wavelength_m / (2 * np.pi)) ** 4
    return make_smoothing_spline(u, y, w=w, lam=lam)


def _derivative(f_xy: BSpline, f_z: BSpline, u: np.ndarray, order: int) -> np.ndarray:
    return np.column_stack([f_xy.derivative(order)(u), f_z.derivative(order)(u)])
