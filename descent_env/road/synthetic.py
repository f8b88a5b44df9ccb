"""Synthetic roads from segments (straights, arcs, clothoids) with grade and bank profiles.

The heading rate dθ/ds of a segment (its ``curvature_*_1pm``, positive turning left) is
linear in s: constant on straights and arcs, ramping on clothoids, so the heading is an
exact quadratic. Grade and bank are piecewise-linear profiles over s. Angles and rates are
exact; the centerline is the tangent integrated with Simpson's rule on a 16× finer grid.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.integrate import cumulative_simpson

from descent_env.errors import RoadDataError
from descent_env.road.ribbon import Road, RoadSegment, SmoothingReport, tangent_vector


@dataclass(frozen=True)
class Segment:
    """One primitive: heading rate ramps linearly from start to end over ``length_m``."""

    length_m: float
    curvature_start_1pm: float = 0.0
    curvature_end_1pm: float = 0.0
    name: str = ""

    def __post_init__(self) -> None:
        if not (np.isfinite(self.length_m) and self.length_m > 0):
            raise ValueError(f"Segment {self.name!r}: length_m must be > 0, got {self.length_m}")


def straight(length_m: float, name: str = "") -> Segment:
    return Segment(length_m, 0.0, 0.0, name)


def arc(length_m: float, radius_m: float, name: str = "") -> Segment:
    """Constant curvature; ``radius_m`` > 0 turns left, < 0 right."""
    if radius_m == 0 or not np.isfinite(radius_m):
        raise ValueError(f"arc {name!r}: radius_m must be finite and non-zero, got {radius_m}")
    return Segment(length_m, 1.0 / radius_m, 1.0 / radius_m, name)


def clothoid(
    length_m: float, curvature_start_1pm: float, curvature_end_1pm: float, name: str = ""
) -> Segment:
    return Segment(length_m, curvature_start_1pm, curvature_end_1pm, name)


def bend(radius_m: float, angle_deg: float, transition_m: float, name: str = "") -> list[Segment]:
    """A clothoid-arc-clothoid bend turning ``angle_deg`` (sign of ``radius_m`` = side)."""
    k = 1.0 / radius_m
    arc_len = np.deg2rad(abs(angle_deg)) * abs(radius_m) - transition_m
    if arc_len <= 0:
        raise ValueError(f"bend {name!r}: transitions of {transition_m} m turn more than {angle_deg} deg")
    return [
        clothoid(transition_m, 0.0, k, name),
        arc(arc_len, radius_m, name),
        clothoid(transition_m, k, 0.0, name),
    ]


def build_road(
    segments: Sequence[Segment],
    *,
    name: str,
    grade_profile: Sequence[tuple[float, float]] = ((0.0, 0.0),),
    bank_profile_rad: Sequence[tuple[float, float]] = ((0.0, 0.0),),
    width_left_m: float = 1.5,
    width_right_m: float = 1.5,
    spacing_m: float = 1.0,
    heading0_rad: float = 0.0,
    origin_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
    notes: Sequence[str] = (),
) -> Road:
    """Build an exact ribbon from segments.

    ``grade_profile`` and ``bank_profile_rad`` are (s_m, value) knots, linear in between
    and constant beyond the ends; grade is positive downhill (pitch = atan(grade)).
    """
    if not segments:
        raise RoadDataError(name, "segments", "no segments")
    lengths = np.array([g.length_m for g in segments])
    starts = np.concatenate([[0.0], np.cumsum(lengths)])
    total = starts[-1]
    n = max(int(round(total / spacing_m)) + 1, 2)
    sub = 16
    s_fine = np.linspace(0.0, total, (n - 1) * sub + 1)

    k0 = np.array([g.curvature_start_1pm for g in segments])
    k1 = np.array([g.curvature_end_1pm for g in segments])
    # heading at each segment start: exact integral of the linear heading rate
    theta_start = heading0_rad + np.concatenate([[0.0], np.cumsum(0.5 * (k0 + k1) * lengths)])

    def heading_and_rate(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        j = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(segments) - 1)
        sig = s - starts[j]
        slope = (k1[j] - k0[j]) / lengths[j]
        return theta_start[j] + k0[j] * sig + 0.5 * slope * sig**2, k0[j] + slope * sig

    grade_s, grade_v = _knots(grade_profile, name, "grade_profile")
    bank_s, bank_v = _knots(bank_profile_rad, name, "bank_profile_rad")

    theta_f, _ = heading_and_rate(s_fine)
    pitch_f = np.arctan(np.interp(s_fine, grade_s, grade_v))
    t = tangent_vector(theta_f, pitch_f)
    xyz = (
        np.asarray(origin_m)
        + np.column_stack([cumulative_simpson(t[:, j], x=s_fine, initial=0.0) for j in range(3)])[::sub]
    )

    s = s_fine[::sub]
    theta, dtheta = heading_and_rate(s)
    grade = np.interp(s, grade_s, grade_v)
    dgrade = _slope(s, grade_s, grade_v)
    seg_names = [(g.name or f"segment {i + 1}") for i, g in enumerate(segments)]
    named = []
    for i, nm in enumerate(seg_names):  # merge consecutive primitives that share a name
        if named and named[-1][0] == nm:
            named[-1][2] = starts[i + 1]
        else:
            named.append([nm, starts[i], starts[i + 1]])
    return Road(
        name=name,
        s_m=s,
        x_m=xyz[:, 0],
        y_m=xyz[:, 1],
        z_m=xyz[:, 2],
        heading_rad=theta,
        pitch_rad=np.arctan(grade),
        bank_rad=np.interp(s, bank_s, bank_v),
        dheading_radpm=dtheta,
        dpitch_radpm=dgrade / (1 + grade**2),
        dbank_radpm=_slope(s, bank_s, bank_v),
        width_left_m=np.full(n, float(width_left_m)),
        width_right_m=np.full(n, float(width_right_m)),
        smoothing=SmoothingReport.exact(len(segments), "exact (synthetic segments)"),
        source=f"synthetic:{name}",
        notes=tuple(notes),
        segments=tuple(RoadSegment(nm, float(a), float(b)) for nm, a, b in named),
    )


def _knots(profile: Sequence[tuple[float, float]], where: str, field: str) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(profile, dtype=float).reshape(-1, 2)
    if len(a) == 0 or not np.isfinite(a).all() or (np.diff(a[:, 0]) <= 0).any():
        raise RoadDataError(where, field, "needs finite (s_m, value) knots with increasing s")
    return a[:, 0], a[:, 1]


def _slope(s: np.ndarray, ks: np.ndarray, kv: np.ndarray) -> np.ndarray:
    """Derivative of the piecewise-linear profile (right-continuous at knots)."""
    if len(ks) < 2:
        return np.zeros_like(s)
    slopes = np.diff(kv) / np.diff(ks)
    j = np.searchsorted(ks, s, side="right") - 1
    inside = (j >= 0) & (j < len(slopes))
    return np.where(inside, slopes[np.clip(j, 0, len(slopes) - 1)], 0.0)


def l218_like(spacing_m: float = 1.0) -> Road:
    """A stand-in for the thesis's L218 descent (its survey data are not public).

    Same statistics as the thesis's case: 1.85 km, about 5 % average grade, eight
    segments, a right-hand hairpin of 20 m radius with its apex near s ≈ 1,480 m, 6.6 m
    wide. The layout of the other bends is ours, not the real road's.
    """
    before = [
        straight(280.0, "S1 straight"),
        *bend(110.0, 55.0, 30.0, "S2 left bend"),
        straight(180.0, "S3 straight"),
        *bend(-60.0, 80.0, 25.0, "S4 right bend"),
        straight(150.0, "S5 straight"),
        *bend(150.0, 45.0, 30.0, "S6 left sweeper"),
    ]
    hairpin = bend(-20.0, 170.0, 15.0, "S8 right hairpin")
    s_before = sum(g.length_m for g in before)
    hairpin_len = sum(g.length_m for g in hairpin)
    s7 = 1480.0 - 0.5 * hairpin_len - s_before  # hairpin apex at s = 1480 m
    run_out = 1850.0 - s_before - s7 - hairpin_len
    segs = [*before, straight(s7, "S7 straight"), *hairpin, straight(run_out, "S8 right hairpin")]
    return build_road(
        segs,
        name="l218-like",
        grade_profile=[
            (0, 0.043),
            (300, 0.052),
            (900, 0.057),
            (1380, 0.053),
            (1440, 0.034),
            (1530, 0.034),
            (1600, 0.043),
            (1850, 0.043),
        ],
        bank_profile_rad=[(0, 0.0), (1430, 0.0), (1460, 0.04), (1505, 0.04), (1535, 0.0)],
        width_left_m=3.3,
        width_right_m=3.3,
        spacing_m=spacing_m,
        notes=(
            "synthetic stand-in for the thesis's L218 descent (real survey not public): "
            "same length, mean grade, segment count, hairpin radius and width; layout invented",
        ),
    )


def procedural_road(seed: int, length_m: float = 1500.0, spacing_m: float = 1.0,
                    radius_m: tuple[float, float] = (8.0, 150.0),
                    width_m: tuple[float, float] = (4.0, 7.0),
                    grade: tuple[float, float] = (0.02, 0.12),
                    straight_m: tuple[float, float] = (15.0, 300.0),
                    angle_deg: tuple[float, float] = (20.0, 180.0)) -> Road:  # fmt: skip
    """A random descent of about ``length_m``, reproducible by ``seed``: straights of
    ``straight_m`` (default 15-300 m) between clothoid bends of ``radius_m`` (log-uniform,
    default 8-150 m) turning ``angle_deg`` (default 20-180°), a grade drawn from ``grade``
    (default 2-12 %, positive downhill) at six knots along the road, unbanked, ``width_m``
    wide (default 4-7 m); no bend tighter than 0.7 × the width (the inner edge stays outside
    the bend's centre). The defaults cover redebus (5 m wide, 11 m hairpins) and
    sa-calobra's hairpins in series; radii (4, 150), widths (3, 7) and grades (−0.07, 0.14)
    reach the 4-5 m OpenStreetMap hairpins, 3 m lanes and counter-slopes of sa-calobra and
    arcalis; straights from 3 m and bends from 5° add the kinks of a digitised centerline
    (arcalis's OSM polyline: bends of 10-20 m in series)."""
    ranges = {"radius_m": radius_m, "width_m": width_m, "grade": grade, "straight_m": straight_m,
              "angle_deg": angle_deg}  # fmt: skip
    for name, (lo, hi) in ranges.items():
        if not (lo <= hi and (name == "grade" or lo > 0)):
            raise ValueError(f"procedural_road: {name} {(lo, hi)} needs low <= high (and low > 0)")
    (r_lo, r_hi), (w_lo, w_hi) = radius_m, width_m
    rng = np.random.default_rng(seed)
    parts: list[tuple[float, ...]] = []  # (length,) straights, (radius, angle, transition) bends
    total = 0.0
    while total < length_m:
        if len(parts) % 2 == 0:
            parts.append((float(rng.uniform(*straight_m)),))
            total += parts[-1][0]
        else:
            radius = float(np.exp(rng.uniform(np.log(r_lo), np.log(r_hi)))) * rng.choice([-1.0, 1.0])
            angle = float(rng.uniform(*angle_deg))
            transition = float(min(rng.uniform(10.0, 30.0), 0.5 * np.deg2rad(angle) * abs(radius)))
            parts.append((radius, angle, transition))
            total += np.deg2rad(angle) * abs(radius) + transition
    knots = np.linspace(0.0, total, 6)
    grades = [(float(s), float(rng.uniform(*grade))) for s in knots]
    width = float(rng.uniform(w_lo, w_hi))
    segs: list[Segment] = []
    for k, part in enumerate(parts):
        if len(part) == 1:
            segs.append(straight(part[0], f"straight {k // 2 + 1}"))
            continue
        radius, angle, transition = part
        radius = float(np.copysign(max(abs(radius), 0.7 * width), radius))  # (transition still fits)
        segs.extend(bend(radius, angle, transition, f"bend {k // 2 + 1}"))
    return build_road(
        segs, name=f"procedural-{seed}", grade_profile=grades, width_left_m=width / 2,
        width_right_m=width / 2, spacing_m=spacing_m, notes=(f"procedural descent, seed {seed}",),
    )  # fmt: skip
