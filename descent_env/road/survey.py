"""Noisy road data: a road as a GPS survey of it would give it.

A planner or an agent that knows the road only from a survey rides the true road with a
wrong map. :func:`surveyed_road` makes that map: the true centerline sampled at fixes
every ``spacing_m``, each fix off horizontally by a Gaussian error correlated along the
road (GPS errors drift over tens of metres rather than jump), fitted by the same ribbon fit
and smoothing as an imported GPX ride. Heights, widths and bank are the true ones (maps take
heights from a terrain model and give a road's edges by its width), so the survey's error is
in its line: heading and curvature. It is returned on the true road's arc-length grid: each
true grid point takes the survey's values at its projection onto the surveyed centerline
(onto the stretch of it about the same arc length, so that a road passing over itself is
not read off its other branch), so s means the same place on both (a braking point
planned at s = 300 m is where the rider is at s = 300 m).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from descent_env.road.files import SMOOTHING
from descent_env.road.fit import fit_ribbon
from descent_env.road.geometry import project_in_windows
from descent_env.road.ribbon import Road

#: each true point is projected onto the survey within ± (WINDOW_SIGMAS σ + WINDOW_M) of the
#: arc length it would have there (scaled by the lengths' ratio): far wider than the survey's
#: local drift along the road (a few σ), far narrower than the arc length between branches
#: that pass over one another (140 m in Sa Calobra's knot)
WINDOW_SIGMAS, WINDOW_M = 10.0, 10.0
_SURVEYED = ("heading_rad", "pitch_rad", "dheading_radpm", "dpitch_radpm", "dbank_radpm")


def correlated_noise(n: int, sigma: float, correlation: float, rng: np.random.Generator) -> np.ndarray:
    """n samples of a stationary Gaussian process of std ``sigma`` whose errors are
    correlated over ``correlation`` samples (white noise through a Gaussian filter,
    rescaled to the requested std)."""
    white = rng.normal(size=n + int(8 * correlation) + 1)
    smooth = (
        gaussian_filter1d(white, max(correlation, 1e-9), mode="wrap")[:n] if correlation > 0 else white[:n]
    )
    return sigma * smooth / max(float(np.std(smooth)), 1e-12)


def surveyed_road(
    road: Road, sigma_m: float, correlation_m: float = 20.0, spacing_m: float = 5.0, seed: int = 0
) -> Road:
    """``road`` as seen through a survey whose fixes (every ``spacing_m``) are off by
    ``sigma_m`` (std, per horizontal axis, correlated over ``correlation_m``), on
    ``road``'s grid."""
    if not (np.isfinite(sigma_m) and sigma_m >= 0):
        raise ValueError(f"surveyed_road: sigma_m must be >= 0, got {sigma_m}")
    if not (spacing_m > 0 and correlation_m >= 0):
        raise ValueError(
            f"surveyed_road: spacing_m must be > 0 and correlation_m >= 0, got {spacing_m}, {correlation_m}"
        )
    if sigma_m == 0:
        return road
    rng = np.random.default_rng(seed)
    s_fix = np.linspace(road.s_m[0], road.s_m[-1], max(int(round(road.length_m / spacing_m)), 5) + 1)
    xyz = road.world(s_fix, 0.0)
    for axis in (0, 1):  # horizontal: heights come from a terrain model, not the fixes
        xyz[:, axis] += correlated_noise(len(s_fix), sigma_m, correlation_m / spacing_m, rng)
    survey = fit_ribbon(
        xyz, name=f"{road.name} surveyed ±{sigma_m:g} m", source=f"survey of {road.name}",
        closed=road.closed, bank_rad=road.interp(s_fix, "bank_rad"),
        width_left_m=road.interp(s_fix, "width_left_m"), width_right_m=road.interp(s_fix, "width_right_m"),
        smoothing=SMOOTHING["gpx"], spacing_m=road.spacing_m,
    )  # fmt: skip
    # where each true grid point lies on the survey: its projection onto the stretch of the
    # survey about the same arc length (the nearest point overall can lie on another branch
    # where the road passes over itself: Sa Calobra's 270° knot), kept increasing
    centre = np.column_stack([survey.x_m, survey.y_m, survey.z_m])
    expect = survey.s_m[0] + (road.s_m - road.s_m[0]) * (survey.length_m / road.length_m)
    window = WINDOW_SIGMAS * sigma_m + WINDOW_M
    first = np.searchsorted(survey.s_m, expect - window) - 1
    last = np.searchsorted(survey.s_m, expect + window)
    j, t, _ = project_in_windows(road.world(road.s_m, 0.0), centre, first, last)
    s_survey = np.maximum.accumulate(survey.s_m[j] + t * np.diff(survey.s_m)[j])
    fields = {k: np.interp(s_survey, survey.s_m, getattr(survey, k)) for k in _SURVEYED}
    return Road(
        name=survey.name, s_m=road.s_m, x_m=road.x_m, y_m=road.y_m, z_m=road.z_m, bank_rad=road.bank_rad,
        width_left_m=road.width_left_m, width_right_m=road.width_right_m, closed=road.closed,
        smoothing=survey.smoothing, source=survey.source,
        notes=(*road.notes, f"surveyed: fixes every {spacing_m:g} m, error {sigma_m:g} m over "
               f"{correlation_m:g} m, seed {seed}"),
        segments=road.segments, origin_deg=road.origin_deg, **fields,
    )  # fmt: skip
