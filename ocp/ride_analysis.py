"""Where a recorded rider loses time against the optimum (thesis §5.6, Zignoli et al. 2022).

For each run found by :func:`descent_env.rides.runs.find_runs`, three rides over the same course,
all entering at the rider's measured speed through the start gate:

* the rider: time against s from the fixes (linear between them, so the course time is
  the gate-crossing time), the speed from a smoothing spline of s(t), and the line n(s) from
  a smoothing spline of the fixes' offsets, kept inside the road (see :func:`rider_profile`);
* the fixed-line optimum: the OCP on the rider's line, speed only;
* the free optimum: the OCP with line, entry offset and heading free.

Since the rider's line is one of the lines the free optimum may take, free ≤ fixed, and the
loss splits exactly: rider − free = (fixed − free, line choice) + (rider − fixed, speed and
braking); per segment of the road too (a segment per corner, cut halfway between corners).
The speed part can come out negative where the estimated line is wrong (consumer GPS is
good to a few metres, about a lane), so the line estimate's quality is reported with it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.integrate import cumulative_trapezoid

from descent_env.envelope.query import Envelope
from descent_env.physics.dynamics import path_forces
from descent_env.physics.loads import Loads
from descent_env.physics.params import RiderBike
from descent_env.rides.runs import RideOnRoad, Run, plan_to_road
from descent_env.road.fit import lowpass
from descent_env.road.ribbon import Road
from ocp.min_time import OcpOptions, node_grid, solve_min_time
from ocp.solution import CORNER_RADIUS_M, Solution

BRAKING_MIN_DROP_MPS = 0.5  # a corner is braked for when the speed drops by more than this
BRAKE_PLATEAU_MPS = 0.05  # the brake point: the last point this close to the top speed before the corner


@dataclass(frozen=True)
class RiderProfile:
    """A rider's run on a grid of s: time since the start gate, speed, estimated line."""

    s_m: np.ndarray
    t_s: np.ndarray
    v_mps: np.ndarray
    n_m: np.ndarray  # the line estimate, inside the usable road
    line_error_m: float  # RMS lateral distance of the fixes from that line
    clipped_share: float  # share of the grid where the smoothed fixes lay off the usable road

    @property
    def time_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])


@dataclass(frozen=True)
class ProfileFit:
    """How a rider's profile is estimated from the fixes (see :func:`rider_profile`); the
    defaults suit 1 Hz consumer GPS."""

    line_wavelength_m: float = 30.0
    speed_wavelength_s: float = 4.0
    edge_margin_m: float = 0.25


def rider_profile(
    road: Road, mapped: RideOnRoad, run: Run, s_m: np.ndarray, fit: ProfileFit = ProfileFit()
) -> RiderProfile:
    """The rider's time, speed and line on the grid ``s_m`` (inside the run's gates).

    Fixes with the same time stamp are averaged. The speed is that of the plan positions
    smoothed in time (half gain at ``fit.speed_wavelength_s``); s(t) is the share of the run's
    distance ridden, mapped onto the course between the gates (the projection's s is no use
    for it in a hairpin, where a fix a few metres off may project anywhere around the bend).
    The line is the offsets' smoothing spline
    (half gain at ``fit.line_wavelength_m``), pulled to ``fit.edge_margin_m`` inside the edges where
    it leaves the road and smoothed once more over a fifth of that wavelength.
    """
    idx = np.arange(run.first, run.last + 1)
    idx = idx[np.isfinite(mapped.s_m[idx])]
    t_raw, inverse = np.unique(mapped.t_s[idx], return_inverse=True)
    count = np.bincount(inverse)
    s_raw = np.bincount(inverse, mapped.s_m[idx]) / count
    n_raw = np.bincount(inverse, mapped.n_m[idx]) / count
    # progress along the road: the distance ridden, from the fixes' plan positions smoothed
    # in time (over the run and a wavelength either side, so the gates are not at the
    # spline's ends), stretched to cross the gates at their times
    t_gate = np.array([run.t_start_s, run.t_end_s])
    near = np.flatnonzero(np.abs(mapped.t_s - t_gate.mean()) <= np.ptp(t_gate) / 2 + fit.speed_wavelength_s)
    t_all, inv_all = np.unique(mapped.t_s[near], return_inverse=True)
    xy = np.column_stack([np.bincount(inv_all, mapped.xy_m[near, k]) / np.bincount(inv_all) for k in (0, 1)])
    velocity = lowpass(t_all, xy, fit.speed_wavelength_s).derivative()
    t_fine = np.linspace(*t_gate, max(int(20 * np.ptp(t_gate)), 50))
    speed = np.hypot(*velocity(t_fine).T)
    d = cumulative_trapezoid(speed, t_fine, initial=0.0)
    s_fine = s_m[0] + (s_m[-1] - s_m[0]) * d / d[-1]  # the share of the run ridden, as s
    t = np.interp(s_m, s_fine, t_fine)
    v = np.interp(t, t_fine, speed)
    t -= run.t_start_s
    wl = road.interp(s_m, "width_left_m") - fit.edge_margin_m
    wr = road.interp(s_m, "width_right_m") - fit.edge_margin_m
    order = np.argsort(s_raw)
    line = lowpass(s_raw[order], n_raw[order], fit.line_wavelength_m)(s_m)
    clipped = (line > wl) | (line < -wr)
    line = np.clip(lowpass(s_m, np.clip(line, -wr, wl), fit.line_wavelength_m / 5)(s_m), -wr, wl)
    error = float(np.sqrt(np.mean((n_raw - np.interp(s_raw, s_m, line)) ** 2)))
    return RiderProfile(s_m, t, v, line, error, float(np.mean(clipped)))


@dataclass(frozen=True)
class RiderGG:
    """What the rider's estimated path asked of the tyres over the run: the accelerations in
    the driving frame (inverse dynamics of the path, :func:`descent_env.physics.dynamics.path_forces`)
    and the share of the tyres' grip they used under the road's loads there
    (:meth:`Envelope.grip_usage`: 1 = on the envelope's edge; the power limit left out)."""

    s_m: np.ndarray
    ax_mps2: np.ndarray
    ay_mps2: np.ndarray
    usage: np.ndarray


def rider_gg(road: Road, envelope: Envelope, mapped: RideOnRoad, run: Run,
             fit: ProfileFit = ProfileFit()) -> RiderGG:  # fmt: skip
    """The rider's accelerations and grip usage over the run, from the fixes: their plan
    positions smoothed in time (half gain at ``fit.speed_wavelength_s``, as the speed of
    :func:`rider_profile`), put on the road as (s, n)(t), smoothed again, differentiated
    analytically and run backwards through the model (:func:`path_forces`). As sharp as
    the fixes allow: 1 Hz consumer GPS blurs the peaks over a few seconds, and a fix's
    metres of error become m/s² in a tight bend, which reads as grip used beyond 1."""
    near = np.flatnonzero(np.abs(mapped.t_s - 0.5 * (run.t_start_s + run.t_end_s))
                          <= 0.5 * run.time_s + fit.speed_wavelength_s)  # fmt: skip
    t_all, inverse = np.unique(mapped.t_s[near], return_inverse=True)
    xy = np.column_stack([np.bincount(inverse, mapped.xy_m[near, k]) / np.bincount(inverse) for k in (0, 1)])
    t = np.linspace(run.t_start_s, run.t_end_s, max(int(10 * run.time_s), 50))
    s, n, _ = plan_to_road(road, lowpass(t_all, xy, fit.speed_wavelength_s)(t), t)
    s_fit, n_fit = lowpass(t, s, fit.speed_wavelength_s), lowpass(t, n, fit.speed_wavelength_s)
    s, n = s_fit(t), n_fit(t)
    f = path_forces(road, s, s_fit(t, 1), s_fit(t, 2), n, n_fit(t, 1), n_fit(t, 2))
    loads = Loads.at(road, s, n, f["chi_rad"], f["v_mps"])
    return RiderGG(s, f["ax_mps2"], f["ay_mps2"], envelope.grip_usage(f["ax_mps2"], f["ay_mps2"], loads))


USAGE_PERCENTILE = 90  # a corner's usage: exceeded over a tenth of it (a peak would be the noise's)


def usage_by_segment(s_m: np.ndarray, usage: np.ndarray, segments: list[tuple[str, float, float]]) -> list:
    """Per segment: the share of the envelope (or grip) used over its busiest tenth (the 90th
    percentile: robust to the spikes that differentiating a measured path makes) and on
    average."""
    rows = []
    for name, a, b in segments:
        u = usage[(s_m >= a) & (s_m <= b)]
        u = np.where(np.isfinite(u), u, np.nan)  # (inf: an estimate that lifts the rider off the road)
        rows.append({"segment": name, "grip_usage_p90": _p90(u), "mean_grip_usage": float(np.nanmean(u))})
    return rows


def _p90(usage: np.ndarray) -> float:
    return float(np.nanpercentile(np.where(np.isfinite(usage), usage, np.nan), USAGE_PERCENTILE))


def corner_segments(road: Road, s_start_m: float, s_end_m: float) -> list[tuple[str, float, float]]:
    """One segment per corner (a stretch with radius < 100 m), cut halfway between corners."""
    s = np.arange(s_start_m, s_end_m, 1.0)
    curved = np.abs(road.interp(s, "omega_z")) > 1 / CORNER_RADIUS_M
    edges = np.flatnonzero(np.diff(np.concatenate([[0], curved.astype(int), [0]])))
    starts, ends = s[edges[::2]], s[np.minimum(edges[1::2], len(s) - 1)]
    cuts = [s_start_m, *(0.5 * (ends[:-1] + starts[1:])), s_end_m]
    pairs = zip(cuts, cuts[1:], strict=False)
    return [(f"corner {i + 1}", float(a), float(b)) for i, (a, b) in enumerate(pairs)]


def braking(s_m: np.ndarray, v_mps: np.ndarray, segments: list[tuple[str, float, float]]) -> list[dict]:
    """Per segment: the minimum-speed point and the brake point (the last point before it
    at the segment's top speed there, within 0.05 m/s), the braking distance and mean
    deceleration (v_b² − v_min²)/(2 d). No brake point where the speed drops by < 0.5 m/s."""
    out = []
    for name, a, b in segments:
        k = np.flatnonzero((s_m >= a) & (s_m <= b))
        i = k[int(np.argmin(v_mps[k]))]
        before = v_mps[k[0] : i + 1]
        j = k[0] + int(np.flatnonzero(before >= before.max() - BRAKE_PLATEAU_MPS)[-1])
        row = {"segment": name, "min_speed_mps": float(v_mps[i]), "min_speed_s_m": float(s_m[i])}
        drop = v_mps[j] - v_mps[i]
        if drop > BRAKING_MIN_DROP_MPS:
            d = float(s_m[i] - s_m[j])
            row |= {
                "brake_s_m": float(s_m[j]),
                "brake_speed_mps": float(v_mps[j]),
                "braking_distance_m": d,
                "mean_decel_mps2": float((v_mps[j] ** 2 - v_mps[i] ** 2) / (2 * d)),
            }
        else:
            row |= {"brake_s_m": None, "brake_speed_mps": None}
            row |= {"braking_distance_m": 0.0, "mean_decel_mps2": 0.0}
        out.append(row)
    return out


@dataclass(frozen=True)
class RunAnalysis:
    """One run against its free and fixed-line optima."""

    run: Run
    v0_mps: float
    rider: RiderProfile
    free: Solution
    fixed: Solution
    segments: list[tuple[str, float, float]]
    line_tolerance_m: float
    gg: RiderGG
    road: Road
    envelope: Envelope

    @property
    def converged(self) -> bool:
        return self.free.converged and self.fixed.converged

    def segment_table(self) -> list[dict]:
        def dt(t_of_s, s, a, b):
            return float(np.interp(b, s, t_of_s) - np.interp(a, s, t_of_s))

        rows = []
        for name, a, b in self.segments:
            rider = dt(self.rider.t_s, self.rider.s_m, a, b)
            free = dt(self.free.t_s, self.free.s_m, a, b)
            fixed = dt(self.fixed.t_s, self.fixed.s_m, a, b)
            rows.append(
                {
                    "segment": name,
                    "s_start_m": a,
                    "s_end_m": b,
                    "time_s": rider,
                    "optimal_time_s": free,
                    "fixed_line_optimal_time_s": fixed,
                    "line_loss_s": fixed - free,
                    "speed_loss_s": rider - fixed,
                }
            )
        return rows

    @property
    def optimal_grip_usage(self) -> np.ndarray:
        """The free optimum's grip usage (as the rider's: the power limit left out)."""
        f = self.free
        loads = Loads.at(self.road, f.s_m, f.n_m, f.chi_rad, f.v_mps)
        return self.envelope.grip_usage(f.ax_mps2, f.ay_mps2, loads, f.margin_mps2)

    def corner_table(self) -> list[dict]:
        """Brake and minimum-speed points and the grip used per corner: the rider against
        the free optimum."""
        rider = braking(self.rider.s_m, self.rider.v_mps, self.segments)
        opt = braking(self.free.s_m, self.free.v_mps, self.segments)
        rider_use = usage_by_segment(self.gg.s_m, self.gg.usage, self.segments)
        opt_use = usage_by_segment(self.free.s_m, self.optimal_grip_usage, self.segments)
        return [
            {"segment": r["segment"]}
            | {f"rider_{k}": v for k, v in (r | ru).items() if k != "segment"}
            | {f"optimal_{k}": v for k, v in (o | ou).items() if k != "segment"}
            for r, o, ru, ou in zip(rider, opt, rider_use, opt_use, strict=True)
        ]

    def summary(self) -> dict[str, object]:
        free, fixed, rider = self.free.time_s, self.fixed.time_s, float(self.run.time_s)
        return {
            "t_start_s": round(self.run.t_start_s, 2),
            "entry_speed_mps": round(self.v0_mps, 3),
            "time_s": round(rider, 3),
            "optimal_time_s": round(free, 3),
            "fixed_line_optimal_time_s": round(fixed, 3),
            "loss_s": round(rider - free, 3),
            "line_loss_s": round(fixed - free, 3),
            "speed_loss_s": round(rider - fixed, 3),
            "optimal_status": self.free.status,
            "fixed_line_status": self.fixed.status,
            "converged": self.converged,
            "grip_usage_p90": round(_p90(self.gg.usage), 3),
            "optimal_grip_usage_p90": round(_p90(self.optimal_grip_usage), 3),
            "line_estimate": {
                "fix_error_rms_m": round(self.rider.line_error_m, 2),
                "off_road_share": round(self.rider.clipped_share, 3),
                "tolerance_m": round(self.line_tolerance_m, 2),
            },
            "segments": [
                {k: round(v, 3) if isinstance(v, float) else v for k, v in r.items()}
                for r in self.segment_table()
            ],
            "corners": self.corner_table(),
        }


def analyse_run(
    road: Road,
    rider: RiderBike,
    mapped: RideOnRoad,
    run: Run,
    start_m: float,
    end_m: float,
    envelope: Envelope | None = None,
    spacing_m: float = 1.0,
    segments: list[tuple[str, float, float]] | None = None,
    line_tolerance_m: float | None = None,
    fit: ProfileFit = ProfileFit(),
) -> RunAnalysis:
    """The rider's run between the gates against its free and fixed-line optima.

    ``line_tolerance_m``: the "fixed" line may move this far either side of the estimated
    line (0: exactly on it). None takes the fixes' RMS distance from the estimate: with
    consumer GPS the rider's line is not known better, and fixing a line that the rider did
    not ride would charge the rider with a loss that is the GPS's. ``fit``: how the rider's
    profile is estimated (:func:`rider_profile`).
    """
    env = (envelope or Envelope.for_rider(rider)).with_rider(rider)
    grid = node_grid(road, OcpOptions(s_start_m=start_m, s_end_m=end_m, spacing_m=spacing_m))
    profile = rider_profile(road, mapped, run, grid, fit)
    v0 = float(profile.v_mps[0])  # the smoothed speed through the start gate
    base = OcpOptions(s_start_m=start_m, s_end_m=end_m, spacing_m=spacing_m, v0_mps=v0)
    free = solve_min_time(road, rider, replace(base, n0_m=None, chi0_rad=None), env)
    tol = profile.line_error_m if line_tolerance_m is None else line_tolerance_m
    if tol > 0:
        band = (profile.s_m, profile.n_m - tol, profile.n_m + tol)
        fixed_opts = replace(base, line_band=band, n0_m=None, chi0_rad=None)
    else:
        fixed_opts = replace(base, fixed_line=(profile.s_m, profile.n_m))
    fixed = solve_min_time(road, rider, fixed_opts, env)
    segments = segments or corner_segments(road, start_m, end_m)
    gg = rider_gg(road, env, mapped, run, fit)
    return RunAnalysis(run, v0, profile, free, fixed, segments, tol, gg, road, env)
