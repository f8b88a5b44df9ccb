"""Noisy road data: a road as a GPS survey of it would give it.

A planner or an agent that knows the road only from a survey rides the true road with a
wrong map. :func:`surveyed_road` makes that map: the true centerline sampled at fixes
every ``spacing_m``, each fix off horizontally by a Gaussian error correlated along the
road (GPS errors drift over tens of metres rather than jump), fitted by the same ribbon fit
and smoothing as an imported GPX ride. Heights, widths and bank are the true ones (maps take
heights from a terrain model and give a road's edges by its width), so the survey's error is
in its line: heading and curvature. It is returned on the true road's arc-length grid: each
true grid point takes the survey's values where its fix lies on the survey (each fix
projected onto the stretch of the survey about the same arc length, interpolated between
fixes), so s means the same place on both (a braking point planned at s = 300 m is where
the rider is at s = 300 m).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.ndimage import gaussian_filter1d

from descent_env.road.files import SMOOTHING
from descent_env.road.fit import fit_ribbon
from descent_env.road.geometry import project_in_windows
from descent_env.road.ribbon import Road

#: each fix is projected onto the survey within ± (WINDOW_SIGMAS σ + WINDOW_M) of the arc
#: length the fixes' own path gives it (scaled to the survey's length): wider than that
#: estimate's error (measured: up to 3.6 m at σ 2 m on the bundled roads), far narrower
#: than the arc length between branches that pass over one another (140 m in Sa Calobra's
#: knot) up to σ of about 40 m
WINDOW_SIGMAS, WINDOW_M = 3.0, 10.0
MIN_STRETCH = 0.1  # survey metres per metre of road, at least
_RATES = ("dheading_radpm", "dpitch_radpm")
_SURVEYED = ("heading_rad", "pitch_rad", *_RATES)  # (bank is the road's own, as its widths)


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
    # where each place of the road lies on the survey: where its own fix lies on the fitted
    # map (the fit passes within its smoothing of each fix), projected onto the stretch of the
    # map about the same arc length, kept increasing, and interpolated between the fixes.
    # Projecting the true grid instead reads a place off the wrong leg of a hairpin the
    # survey displaced (a 5 m hairpin of Sa Calobra lost 2/3 of its turn) and off the other
    # branch where the road passes over itself (its 270° knot: the map had no loop)
    centre = np.column_stack([survey.x_m, survey.y_m, survey.z_m])
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xyz, axis=0), axis=1))])
    expect = survey.s_m[0] + chord * (survey.length_m / chord[-1])  # the fixes' own path, scaled
    window = WINDOW_SIGMAS * sigma_m + WINDOW_M
    first = np.searchsorted(survey.s_m, expect - window) - 1
    last = np.searchsorted(survey.s_m, expect + window)
    j, t, _ = project_in_windows(xyz, centre, first, last)
    # increasing, at least MIN_STRETCH survey metres per metre of road: a fix projected
    # behind its predecessor (a survey far noisier than the road is wide) leaves no flat step
    s_raw = survey.s_m[j] + t * np.diff(survey.s_m)[j]
    s_at_fix = np.maximum.accumulate(s_raw - MIN_STRETCH * s_fix) + MIN_STRETCH * s_fix
    warp = PchipInterpolator(s_fix, s_at_fix)  # monotone, with a continuous slope
    s_survey = warp(road.s_m)
    fields = {k: np.interp(s_survey, survey.s_m, getattr(survey, k)) for k in _SURVEYED}
    # the map's rates per metre of the road's own grid: the survey's, times its metres per
    # metre of road, so that the map turns by its heading's change (∫ dθ/ds ds = Δθ)
    stretch = warp.derivative()(road.s_m)
    for k in _RATES:
        fields[k] = fields[k] * stretch
    if road.closed:  # one place at both ends of a loop: its first node's values (the heading
        for k in _SURVEYED:  # a whole number of turns on, as the road's)
            fields[k][-1] = fields[k][0] + (getattr(road, k)[-1] - getattr(road, k)[0])
    return Road(
        name=survey.name, s_m=road.s_m, x_m=road.x_m, y_m=road.y_m, z_m=road.z_m, bank_rad=road.bank_rad,
        dbank_radpm=road.dbank_radpm,
        width_left_m=road.width_left_m, width_right_m=road.width_right_m, closed=road.closed,
        smoothing=survey.smoothing, source=survey.source,
        notes=(*road.notes, f"surveyed: fixes every {spacing_m:g} m, error {sigma_m:g} m over "
               f"{correlation_m:g} m, seed {seed}"),
        segments=road.segments, origin_deg=road.origin_deg, **fields,
    )  # fmt: skip
