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
from scipy.integrate import cumulative_trapezoid
from scipy.interpolate import CubicSpline
from scipy.linalg import solveh_banded

from descent_env.errors import RoadDataError, check_finite
from descent_env.road.geometry import project_to_polyline
from descent_env.road.ribbon import Road, RoadSegment, SmoothingReport, tangent_vector

MIN_FIT_POINTS = 5  # fewer points (a short polygon) are densified linearly first
REPARAMETRISATIONS = 2  # refits on the arc length of the previous fit
END_REFITS = 4  # then refits of an open road's ends padded by the previous fit's continuation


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


MAX_COORDINATE_M = 2.1e7  # half the equator: beyond it a number is no projected coordinate
MAX_ELEVATION_M = 20_000.0  # |z|: Everest is 8,849 m, the Dead Sea shore -430 m
MAX_STEP_M = 500.0  # between consecutive points in plan: more is a gap, not a road to fit
MAX_RISE_M, MAX_POINT_GRADE = 25.0, 1.0  # between points: a rise over both is a glitch


def check_points(xyz: np.ndarray, where: str, closed: bool = False) -> np.ndarray:
    """Validate raw centerline points (n, 3): finite, at least two, no repeated point,
    no coordinate beyond any map, no gap over 500 m, no elevation jump (over 25 m and
    over a 100 % grade) between neighbours.

    A closed loop whose last point repeats its first has that last point dropped.
    """
    xyz = np.asarray(xyz, dtype=float)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise RoadDataError(where, "points", f"expected an (n, 3) array, got shape {xyz.shape}")
    if len(xyz) == 0:
        raise RoadDataError(where, "points", "no points (empty file?)")
    check_finite(xyz, where, "points", lambda i: f"at point {i}")
    if closed and len(xyz) > 2 and np.linalg.norm(xyz[-1] - xyz[0]) < 1e-6:
        xyz = xyz[:-1]
    if len(xyz) < 2:
        raise RoadDataError(where, "points", f"{len(xyz)} point(s); a road needs at least 2")
    far = np.abs(xyz[:, :2]) > MAX_COORDINATE_M
    if far.any():
        i, k = np.argwhere(far)[0]
        raise RoadDataError(
            where, "points", f"coordinate {'xyz'[k]} = {xyz[i, k]:g} m at point {i} is beyond any map "
            f"projection (|value| <= {MAX_COORDINATE_M:g} m); metres expected",
        )  # fmt: skip
    step = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
    if (step < 1e-6).any():
        i = int(np.argmax(step < 1e-6))
        raise RoadDataError(
            where, "points", f"duplicate consecutive points {i} and {i + 1} at {xyz[i].tolist()}"
        )
    plan = np.hypot(*np.diff(xyz[:, :2], axis=0).T)
    if plan.max() > MAX_STEP_M:
        i = int(np.argmax(plan))
        raise RoadDataError(
            where, "points", f"points {i} and {i + 1} are {plan[i]:.0f} m apart (at most {MAX_STEP_M:g} m): "
            "a gap in the data, or two pieces joined; split the file there or add points",
        )  # fmt: skip
    rise = np.abs(np.diff(xyz[:, 2]))
    steep = rise > np.maximum(MAX_RISE_M, MAX_POINT_GRADE * plan)
    if steep.any():
        i = int(np.argmax(steep))
        raise RoadDataError(
            where, "points", f"the elevation jumps by {rise[i]:.5g} m over {plan[i]:.1f} m between points "
            f"{i} and {i + 1} (a grade of {100 * rise[i] / max(plan[i], 1e-9):.0f} %): a bad elevation there",
        )  # fmt: skip
    high = np.abs(xyz[:, 2]) > MAX_ELEVATION_M
    if high.any():
        i = int(np.argmax(high))
        raise RoadDataError(where, "points", f"elevation z = {xyz[i, 2]:g} m at point {i} is none on Earth")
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
    origin_deg: tuple[float, float] | None = None,
) -> Road:
    """Fit a :class:`Road` through centerline points ``xyz`` (n, 3) in metres
    (``origin_deg``: the latitude and longitude of x = y = 0, for geographic data).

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

    # First parameter: chord length. Dense noisy points make chords longer than the road,
    # so the fit is repeated with each point's arc length on the previous fit (its foot
    # point, found by Newton steps from its old parameter): λ then acts in metres of road.
    u = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xyz, axis=0), axis=1))])
    perimeter = u[-1] + np.linalg.norm(xyz[0] - xyz[-1]) if closed else u[-1]
    # Then an open road's ends are refitted a few times: each fit's continuation pads the
    # next one's ends (_end_padding), converging on the road's own end curvature.
    fits = None
    for it in range(REPARAMETRISATIONS + 1 + (0 if closed else END_REFITS)):
        pad = fits if it > REPARAMETRISATIONS else None
        fits = _fit_splines(u, perimeter, xyz, per_point, closed, smoothing, pad)
        f_xy, f_z = fits["xy"], fits["z"]
        u_fine, s_fine = _arc_length_table(f_xy, f_z, perimeter, spacing_m)
        length = s_fine[-1]
        if length <= 0:
            raise RoadDataError(source, "points", "the points span no length")
        if it >= REPARAMETRISATIONS:
            continue
        s_pts = np.interp(_foot_parameters(f_xy, f_z, xyz, u), u_fine, s_fine)
        if closed:
            s_pts = np.mod(s_pts, length)
        order = np.argsort(s_pts, kind="stable")
        xyz, s_pts = xyz[order], s_pts[order]
        per_point = {k: v[order] for k, v in per_point.items()}
        # strictly increasing: ties (points abreast) get 0.1 mm apart
        u = s_pts[0] + np.concatenate([[0.0], np.cumsum(np.maximum(np.diff(s_pts), 1e-4))])
        if not closed:
            u = u - u[0]
        perimeter = length if closed else u[-1]
    f_bank, f_wl, f_wr = fits["bank"], fits["wl"], fits["wr"]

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
        origin_deg=origin_deg,
    )


def bank_from_bounds(
    left: np.ndarray, right: np.ndarray, heading: np.ndarray, pitch: np.ndarray
) -> np.ndarray:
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
    a = np.asarray(value, dtype=float)
    a = np.full(n, float(a)) if a.ndim == 0 else a
    if a.shape != (n,):
        raise RoadDataError(where, field, f"has {a.size} values for {n} points")
    check_finite(a, where, field, lambda i: f"at point {i}")
    return a


def _fit_splines(
    u: np.ndarray,
    perimeter: float,
    xyz: np.ndarray,
    per_point: dict[str, np.ndarray],
    closed: bool,
    smoothing: Smoothing,
    previous: dict[str, CubicSpline] | None = None,
) -> dict[str, CubicSpline]:
    """Smoothing splines of position, bank and widths over the parameter u; a closed loop
    is padded with its own ends (one perimeter away) so that the fit wraps. An open road
    with a ``previous`` fit has its position padded beyond both ends by that fit's
    continuation (:func:`_end_padding`), so that the spline's natural end conditions
    (zero second derivative: no curvature) fall outside the road."""
    n_in = len(u)
    if closed:
        pad = _pad_count(u, perimeter, smoothing)
        idx = np.arange(-pad, n_in + pad + 1)
        lap = np.floor_divide(idx, n_in)
        idx = np.mod(idx, n_in)
        u, xyz = u[idx] + lap * perimeter, xyz[idx]
        per_point = {k: v[idx] for k, v in per_point.items()}
    if len(u) < MIN_FIT_POINTS:  # a few points of a straight or polygon: densify
        u_new = np.linspace(u[0], u[-1], MIN_FIT_POINTS)
        xyz = np.stack([np.interp(u_new, u, xyz[:, j]) for j in range(3)], axis=1)
        per_point = {k: np.interp(u_new, u, v) for k, v in per_point.items()}
        u = u_new
    w = _spacing_weights(u)
    # the plan is padded: its natural ends would straighten every bend. The elevation is
    # not: its natural ends leave the grade as it is (only the vertical curvature goes to
    # 0 at the last metre), where extrapolating a DEM's curvature over a long vertical
    # wavelength (400 m for geographic points) would move the ends' heights by metres.
    fit_xy = (u, xyz, w)
    if previous is not None and not closed:
        fit_xy = _end_padding(u, xyz, previous, smoothing.horizontal_m)
    return {
        "xy": _smooth(fit_xy[0], fit_xy[1][:, :2], fit_xy[2], smoothing.horizontal_m),
        "z": _smooth(u, xyz[:, 2], w, smoothing.vertical_m),
        "bank": _smooth(u, per_point["bank"], w, smoothing.bank_m),
        "wl": _smooth(u, per_point["wl"], w, smoothing.width_m),
        "wr": _smooth(u, per_point["wr"], w, smoothing.width_m),
    }


END_INSET = 4.0  # the continuation starts this many filter lengths (λ^¼) inside each end
END_PAD = 8.0  # and reaches this many beyond it: the natural end's pull falls below 0.5 %


def _end_padding(
    u: np.ndarray, xyz: np.ndarray, previous: dict[str, CubicSpline], wavelength_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(u, xyz, weights) with points added beyond both ends along the previous fit's
    continuation (:func:`_continuation`), ``END_PAD`` filter lengths long: the spline's
    natural end conditions (zero second derivative, i.e. no curvature) then act beyond
    the road, which keeps its own plan curvature to its last metre. The filter length is
    λ^¼ = wavelength / 2π (:func:`smoothing_spline`), 1 m at least; roads shorter than
    four insets are left as they are."""
    scale = max(wavelength_m / (2 * np.pi), 1.0)
    inset, reach = END_INSET * scale, END_PAD * scale
    if u[-1] - u[0] < 4 * inset:
        return u, xyz, _spacing_weights(u)
    step = max(min(float(np.median(np.diff(u))), 1.0), 0.05)
    before, after = (_continuation(previous, u[0] + inset, -1.0, inset, reach, step),
                     _continuation(previous, u[-1] - inset, 1.0, inset, reach, step))  # fmt: skip
    u_pad = np.concatenate([u[0] - before[0][::-1], u, u[-1] + after[0]])
    xyz_pad = np.concatenate([before[1][::-1], xyz, after[1]])
    return u_pad, xyz_pad, _spacing_weights(u_pad)


def _continuation(
    fit: dict[str, CubicSpline], u_in: float, sign: float, inset: float, reach: float, step: float
) -> tuple[np.ndarray, np.ndarray]:
    """The fit continued from ``u_in``, an inset inside an end, in the direction ``sign``
    (±1 in u): its curvature there and its rate (over the two insets behind) carried on to
    the end, constant beyond (a clothoid into an arc: arcs and helices exactly), at the
    grade there. Returns the points every ``step`` past the end up to ``reach``:
    (distance past the end, points (k, 3))."""
    f_xy, f_z = fit["xy"], fit["z"]
    d1, z1 = f_xy.derivative(1)(u_in), float(f_z.derivative(1)(u_in))
    speed = float(np.sqrt(d1 @ d1 + z1 * z1))  # |dP/du| (≈ 1: u is the previous fit's arc length)
    kappa = _heading_rate(fit, u_in)
    dkappa = sign * (kappa - _heading_rate(fit, u_in - 2 * sign * inset)) / (2 * inset)
    # walking σ from u_in: heading rate sign κ + κ' min(σ, inset), at the grade of u_in
    sig = np.arange(0.0, inset + reach + step, 0.25 * step)
    ramp = np.minimum(sig, inset)
    turn = sign * kappa * sig + dkappa * (0.5 * ramp**2 + inset * (sig - ramp))  # ∫ heading rate dσ
    theta = np.arctan2(sign * d1[1], sign * d1[0]) + turn
    grade = sign * z1 / speed
    z = float(f_z(u_in)) + grade * sig
    horizontal = np.sqrt(max(1 - grade**2, 0.0))
    x0, y0 = f_xy(u_in)
    x = x0 + cumulative_trapezoid(horizontal * np.cos(theta), sig, initial=0.0)
    y = y0 + cumulative_trapezoid(horizontal * np.sin(theta), sig, initial=0.0)
    keep = np.flatnonzero(sig > inset + 0.5 * step)[::4]
    return sig[keep] - inset, np.column_stack([x[keep], y[keep], z[keep]])


def _heading_rate(fit: dict[str, CubicSpline], u: float) -> float:
    """dθ/dℓ of the fit at u: the plan heading's rate per metre of the 3D curve."""
    d1, d2 = fit["xy"].derivative(1)(u), fit["xy"].derivative(2)(u)
    z1 = float(fit["z"].derivative(1)(u))
    h2 = float(d1 @ d1)
    return float(d1[0] * d2[1] - d1[1] * d2[0]) / h2 / np.sqrt(h2 + z1 * z1)


def _arc_length_table(
    f_xy: CubicSpline, f_z: CubicSpline, u_hi: float, spacing_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Arc length s(u) of the fitted curve on [0, u_hi], trapezoids at spacing/8."""
    m = max(int(np.ceil(u_hi / (spacing_m / 8))), 16) + 1
    u_fine = np.linspace(0.0, u_hi, m)
    speed = np.linalg.norm(_derivative(f_xy, f_z, u_fine, 1), axis=1)
    return u_fine, cumulative_trapezoid(speed, u_fine, initial=0.0)


def _foot_parameters(
    f_xy: CubicSpline, f_z: CubicSpline, xyz: np.ndarray, u: np.ndarray, steps: int = 3
) -> np.ndarray:
    """Parameters of the points' feet on the curve: Newton on |p(u) − x|², from u."""
    d1, d2 = f_xy.derivative(1), f_xy.derivative(2)
    z1, z2 = f_z.derivative(1), f_z.derivative(2)
    for _ in range(steps):
        r = np.column_stack([f_xy(u), f_z(u)]) - xyz
        q = np.column_stack([d1(u), z1(u)])
        q2 = np.column_stack([d2(u), z2(u)])
        hess = np.sum(q * q, 1) + np.sum(r * q2, 1)
        u = u - np.sum(r * q, 1) / np.where(hess > 1e-12, hess, np.sum(q * q, 1))
    return u


def _pad_count(u: np.ndarray, perimeter: float, smoothing: Smoothing) -> int:
    """Points to wrap around each end of a closed loop: 4 of the longest wavelengths."""
    reach = min(4 * max(vars(smoothing).values()) + 20.0, 0.5 * perimeter)
    return int(np.searchsorted(u, reach)) + 2


def _spacing_weights(u: np.ndarray) -> np.ndarray:
    du = np.diff(u)
    return np.concatenate([[du[0]], du[:-1] + du[1:], [du[-1]]]) / 2


def _smooth(u: np.ndarray, y: np.ndarray, w: np.ndarray, wavelength_m: float) -> CubicSpline:
    return smoothing_spline(u, y, w, (wavelength_m / (2 * np.pi)) ** 4)


def lowpass(u: np.ndarray, y: np.ndarray, wavelength: float) -> CubicSpline:
    """The smoothing spline of samples ``y(u)`` that halves the gain at ``wavelength``
    (in the units of u), weighted by the sample spacing so that uneven sampling does not
    change the filter."""
    u = np.asarray(u, dtype=float)
    return _smooth(u, y, _spacing_weights(u), wavelength)


def smoothing_spline(u: np.ndarray, y: np.ndarray, w: np.ndarray, lam: float) -> CubicSpline:
    """The cubic smoothing spline minimising Σ w_i (y_i − g(u_i))² + λ ∫ g''² du.

    Reinsch's algorithm (Green & Silverman 1994, §2.3.3): with the banded matrices Q
    (n × n−2) and R (n−2 × n−2) of the knot spacings, the second derivatives at the inner
    knots solve (R + λ Qᵀ W⁻¹ Q) γ = Qᵀ y and the fitted values are g = y − λ W⁻¹ Q γ; the
    smoothing spline is the natural cubic spline through g. O(n), ``y`` may be (n, k).
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if lam > 0:
        u, y, w = _merge_ties(u, y, np.asarray(w, dtype=float), TIE_SHARE * lam**0.25)
    if lam > 0 and len(u) > 2:
        h = np.diff(u)
        inv = 1.0 / h
        n = len(u)
        # Q's three diagonals: column j (inner knot j+1) has entries at rows j, j+1, j+2
        q0, q1, q2 = inv[:-1], -inv[:-1] - inv[1:], inv[1:]
        winv = 1.0 / w
        # M = R + λ Qᵀ W⁻¹ Q, symmetric pentadiagonal, in upper banded storage (3, n-2)
        band = np.zeros((3, n - 2))
        band[2] = (h[:-1] + h[1:]) / 3 + lam * (q0**2 * winv[:-2] + q1**2 * winv[1:-1] + q2**2 * winv[2:])
        band[1, 1:] = h[1:-1] / 6 + lam * (q1[:-1] * q0[1:] * winv[1:-2] + q2[:-1] * q1[1:] * winv[2:-1])
        band[0, 2:] = lam * q2[:-2] * q0[2:] * winv[2:-2]
        qty = q0[:, None] * _rows(y)[:-2] + q1[:, None] * _rows(y)[1:-1] + q2[:, None] * _rows(y)[2:]
        gamma = solveh_banded(band, qty)
        qg = np.zeros((n, gamma.shape[1]))
        qg[:-2] += q0[:, None] * gamma
        qg[1:-1] += q1[:, None] * gamma
        qg[2:] += q2[:, None] * gamma
        y = (_rows(y) - lam * winv[:, None] * qg).reshape(y.shape)
    return CubicSpline(u, y, bc_type="natural")


#: knots closer than this share of the smoothing length λ^¼ are fitted as one
TIE_SHARE = 1e-3


def _merge_ties(u: np.ndarray, y: np.ndarray, w: np.ndarray, tol: float):
    """Runs of knots less than ``tol`` apart as one knot each: at their weighted mean
    position, with their weighted mean value and their weights summed. Exact for ties
    (Σ w_i (y_i − g)² = (Σ w_i)(ȳ − g)² + a constant, so the minimiser is the same), to
    O(h²) for near-ties; and Reinsch's matrix, whose condition grows as (λ^¼ / h)⁴, stays
    one a Cholesky factorisation takes (points abreast, which fit_ribbon sets 0.1 mm
    apart, made it fail: a ride's repeated runs)."""
    starts = np.flatnonzero(np.concatenate([[True], np.diff(u) >= tol]))
    if len(starts) == len(u):
        return u, y, w
    weight = np.add.reduceat(w, starts)
    means = np.add.reduceat(w[:, None] * _rows(y), starts, axis=0) / weight[:, None]
    return np.add.reduceat(w * u, starts) / weight, means.reshape((len(weight), *y.shape[1:])), weight


def _rows(y: np.ndarray) -> np.ndarray:
    return y.reshape(len(y), -1)


def _derivative(f_xy: CubicSpline, f_z: CubicSpline, u: np.ndarray, order: int) -> np.ndarray:
    return np.column_stack([f_xy.derivative(order)(u), f_z.derivative(order)(u)])
