"""Recorded rides on a road: map GPS fixes to (s, n), find the downhill runs, time them.

Each fix (in time order) is projected in plan onto the road's centerline, near where the
last fix on the road was (within what a rider rides in the time between them): where the
road passes over itself or doubles back in a hairpin, the other branch may be nearer in
plan. Fixes farther than ``max_offset_m`` from the road are off it and ignored. A run is a pass from the gate
at ``start_m`` to the gate at ``end_m`` with s growing (the road runs downhill), on
on-road fixes (off-road ones skipped) without a gap longer than ``max_gap_s``; it is timed by the
gate crossings, interpolated linearly in time between the two fixes on either side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from descent_env.errors import RoadDataError
from descent_env.road.geometry import project_in_windows, project_to_polyline
from descent_env.road.ribbon import Road
from descent_env.road.track import Track


@dataclass(frozen=True)
class RideOnRoad:
    """A ride's fixes on a road: time, arc length, lateral offset (NaN off the road)."""

    t_s: np.ndarray
    s_m: np.ndarray
    n_m: np.ndarray
    offset_m: np.ndarray  # plan distance to the centerline
    xy_m: np.ndarray  # (n, 2) plan positions in the road's frame


@dataclass(frozen=True)
class Run:
    """One timed pass between the gates."""

    t_start_s: float
    t_end_s: float
    first: int  # fix indices of the pass (inclusive)
    last: int

    @property
    def time_s(self) -> float:
        return self.t_end_s - self.t_start_s


def map_to_road(road: Road, ride: Track, max_offset_m: float = 15.0) -> RideOnRoad:
    """Project a ride's fixes onto ``road`` (plan view), in time order."""
    if not ride.has_time:
        raise RoadDataError(ride.source, "time", "the ride has no timestamps: runs cannot be timed")
    if road.origin_deg is None:
        raise RoadDataError(
            road.source or road.name, "origin", "the road has no geographic origin to map a GPS ride onto"
        )
    ride = ride.in_time_order()
    xy = ride.xyz(road.origin_deg)[:, :2]
    s, n, d = plan_to_road(road, xy, ride.time_s, max_offset_m)
    on = d <= max_offset_m
    if not on.any():
        raise RoadDataError(
            ride.source,
            "points",
            f"no fix lies within {max_offset_m:g} m of road {road.name!r} (nearest {d.min():.0f} m)",
        )
    return RideOnRoad(ride.time_s, np.where(on, s, np.nan), np.where(on, n, np.nan), d, xy)


#: Faster than any rider rides a descent: how far along the road a fix may be from the last
MAX_SPEED_MPS = 40.0


def plan_to_road(
    road: Road, xy: np.ndarray, t_s: np.ndarray | None = None, max_offset_m: float = 15.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s, n, plan distance) of plan points (k, 2) in the road's frame: the nearest point
    of the centerline in plan, and the signed offset from it (left positive). With times
    ``t_s`` (increasing) the points are a ride's: each is projected within
    :data:`MAX_SPEED_MPS` × the time since the last point within ``max_offset_m`` of the
    road, plus ``max_offset_m``, of that point's s (else, when none of that stretch is
    within ``max_offset_m``, onto the whole road); on a closed road across its seam too."""
    vertices = np.column_stack([road.x_m, road.y_m])
    j, t, d = project_to_polyline(xy, vertices)
    s = road.s_m[j] + t * road.spacing_m
    if t_s is not None:
        length = road.length_m
        laps = (-length, 0.0, length) if road.closed else (0.0,)
        last = None  # the last point on the road
        for i in range(len(s)):
            if last is not None:
                reach = MAX_SPEED_MPS * (t_s[i] - t_s[last]) + max_offset_m
                gap = s[i] - s[last]
                if road.closed:
                    gap = (gap + length / 2) % length - length / 2
                if abs(gap) > reach:  # out of reach: the nearest within it (a loop's, on either lap)
                    best = min(
                        _nearest_within(road, vertices, xy[i], s[last] + lap - reach, s[last] + lap + reach)
                        for lap in laps
                    )
                    if best[0] <= max_offset_m:
                        d[i], s[i] = best
            if d[i] <= max_offset_m:
                last = i
    heading = road.interp(s, "heading_rad")
    n = (xy[:, 0] - np.interp(s, road.s_m, road.x_m)) * -np.sin(heading) + (
        xy[:, 1] - np.interp(s, road.s_m, road.y_m)
    ) * np.cos(heading)
    return s, n, d


def _nearest_within(road: Road, vertices: np.ndarray, point: np.ndarray, lo_m: float, hi_m: float):
    """(plan distance, s) of the nearest point of the centerline between s = lo and hi
    (inf where that stretch lies off the road's grid)."""
    if hi_m < road.s_m[0] or lo_m > road.s_m[-1]:
        return np.inf, np.nan
    first, last = ((np.array([lo_m, hi_m]) - road.s_m[0]) / road.spacing_m).tolist()
    j, t, d = project_in_windows(point, vertices, [int(first)], [int(np.ceil(last))])
    return float(d[0]), float(road.s_m[j[0]] + t[0] * road.spacing_m)


def find_runs(mapped: RideOnRoad, start_m: float, end_m: float, max_gap_s: float = 10.0) -> list[Run]:
    """The downhill passes from ``start_m`` to ``end_m``, timed at the gates."""
    if not start_m < end_m:
        raise ValueError(f"find_runs: start_m ({start_m}) must be below end_m ({end_m})")
    on = np.flatnonzero(np.isfinite(mapped.s_m))  # off-road fixes are skipped, not fatal
    t, s = mapped.t_s[on], mapped.s_m[on]
    runs: list[Run] = []
    armed: tuple[float, int] | None = None  # time and index of the last start-gate crossing
    for i in range(len(s) - 1):
        a, b = s[i], s[i + 1]
        if t[i + 1] - t[i] > max_gap_s:
            armed = None  # a gap in the record (or off the road too long): no run goes through
            continue
        if a < start_m <= b:
            armed = (t[i] + (start_m - a) / (b - a) * (t[i + 1] - t[i]), i)
        elif b < start_m <= a:  # back up through the start gate
            armed = None
        if armed is not None and a < end_m <= b:
            t_end = t[i] + (end_m - a) / (b - a) * (t[i + 1] - t[i])
            runs.append(Run(armed[0], float(t_end), int(on[armed[1]]), int(on[i + 1])))
            armed = None
    return runs


def gate_speed(mapped: RideOnRoad, run: Run, gate_m: float) -> float:
    """The rider's speed through a gate: Δs/Δt over the on-road fixes on either side."""
    idx = np.arange(run.first, run.last + 1)
    idx = idx[np.isfinite(mapped.s_m[idx])]
    s, t = mapped.s_m[idx], mapped.t_s[idx]
    k = int(np.argmax(s >= gate_m))
    a, b = max(k - 1, 0), min(k + 1, len(s) - 1)
    return float((s[b] - s[a]) / (t[b] - t[a]))
