"""Recorded rides on a road: map GPS fixes to (s, n), find the downhill runs, time them.

The fixes (in time order) are matched to the road's centerline in plan as a hidden Markov
chain (:func:`plan_to_road`): where the road passes over itself or doubles back in a
hairpin, the other branch may be nearer in plan than the rider's own. Fixes farther than
``max_offset_m`` from the road are off it and ignored. A run is a pass from the gate at
``start_m`` to the gate at ``end_m`` with s growing (the road runs downhill), on on-road
fixes (off-road ones skipped) without a gap longer than ``max_gap_s``; it is timed by the
gate crossings, interpolated linearly in time between the two fixes on either side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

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
#: The matching's GPS error (m, std of a fix's distance from the centerline) and the scale
#: (m) of how far a step's distance along the road may differ from its distance in plan
#: (Newson & Krumm 2009, "Hidden Markov map matching through noise and sparseness", eqs. 1-2)
FIX_SIGMA_M = 5.0
ROUTE_BETA_M = 5.0


def plan_to_road(
    road: Road, xy: np.ndarray, t_s: np.ndarray | None = None, max_offset_m: float = 15.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s, n, plan distance) of plan points (k, 2) in the road's frame: the nearest point
    of the centerline in plan, and the signed offset from it (left positive).

    With times ``t_s`` (increasing) the points are a ride's, matched to the road as a
    hidden Markov chain (Newson & Krumm 2009): each point's candidates are the local nearest
    points of the centerline within ``max_offset_m`` (one per branch: both legs of a hairpin,
    both roads at a crossing), weighted by their distance (Gaussian, :data:`FIX_SIGMA_M`);
    a step between candidates of consecutive on-road points by how far its distance along
    the road differs from the points' distance in plan (Laplace, :data:`ROUTE_BETA_M`), and
    ruled out beyond :data:`MAX_SPEED_MPS` × the time between them (at least the record's
    smallest time step: two fixes on one whole-second stamp) + ``max_offset_m`` (on a closed
    road across its seam too). The most likely sequence (Viterbi) is the ride's; where no
    path so far reaches a point's candidates the chain starts again.
    Points with no candidate are off the road: their nearest point in plan is returned."""
    vertices = np.column_stack([road.x_m, road.y_m])
    j, t, d = project_to_polyline(xy, vertices)
    s = road.s_m[j] + t * road.spacing_m
    if t_s is not None:
        for i, (s_i, d_i) in _matched(road, vertices, xy, np.asarray(t_s, dtype=float), max_offset_m).items():
            s[i], d[i] = s_i, d_i
    heading = road.interp(s, "heading_rad")
    n = (xy[:, 0] - np.interp(s, road.s_m, road.x_m)) * -np.sin(heading) + (
        xy[:, 1] - np.interp(s, road.s_m, road.y_m)
    ) * np.cos(heading)
    return s, n, d


def _candidates(road: Road, vertices: np.ndarray, xy: np.ndarray, max_offset_m: float):
    """Per point, (s, plan distance) arrays of its candidates: the local minima along the
    road (across a closed road's seam) of the distance to the vertices within
    ``max_offset_m`` (+ a cell), each refined onto the segments on either side, kept within
    ``max_offset_m``."""
    m = len(vertices) - 1 if road.closed else len(vertices)  # a closed road's last vertex is its first
    near = cKDTree(vertices[:m]).query_ball_point(xy, max_offset_m + road.spacing_m)
    rows = np.repeat(np.arange(len(xy)), [len(v) for v in near])
    cols = np.concatenate([np.asarray(v, dtype=int) for v in near] + [np.zeros(0, dtype=int)])
    key = rows * m + cols
    order = np.argsort(key)
    key, rows, cols = key[order], rows[order], cols[order]  # sorted by point, then vertex
    if not key.size:
        return {}
    dist = np.linalg.norm(vertices[cols] - xy[rows], axis=1)

    def at(k: np.ndarray) -> np.ndarray:  # the point's distance to vertex k: inf outside the ball
        valid = np.ones(k.shape, dtype=bool) if road.closed else (k >= 0) & (k < m)
        k = k % m
        pos = np.minimum(np.searchsorted(key, rows * m + k), len(key) - 1)
        return np.where(valid & (key[pos] == rows * m + k), dist[pos], np.inf)

    minimum = (at(cols - 1) >= dist) & (at(cols + 1) > dist)  # a plateau's last vertex is its minimum
    rows, cols = rows[minimum], cols[minimum]  # each ball's nearest vertex is one: never empty
    before = (cols - 1) % m if road.closed else np.maximum(cols - 1, 0)
    after = np.minimum(cols, len(vertices) - 2)
    (j0, t0, d0), (j1, t1, d1) = (project_in_windows(xy[rows], vertices, seg, seg) for seg in (before, after))
    nearer = d1 < d0
    j, t, d = np.where(nearer, j1, j0), np.where(nearer, t1, t0), np.where(nearer, d1, d0)
    keep = d <= max_offset_m
    rows, s, d = rows[keep], (road.s_m[j] + t * road.spacing_m)[keep], d[keep]
    first = np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]])  # each point's first candidate
    return {int(rows[a]): (s[a:b], d[a:b]) for a, b in zip(first, np.r_[first[1:], len(rows)], strict=True)}


def _matched(road: Road, vertices: np.ndarray, xy: np.ndarray, t_s: np.ndarray, max_offset_m: float):
    """{point: (s, plan distance)} of the on-road points, the Viterbi path of
    :func:`plan_to_road`'s chain."""
    cands = _candidates(road, vertices, xy, max_offset_m)
    length = road.length_m
    # fixes stamped in whole seconds come two to a stamp at 2 Hz: 0 s between them is up to one stamp
    resolution = _time_step(t_s) or 1.0
    matched: dict[int, tuple[float, float]] = {}
    chain: list[tuple[int, np.ndarray]] = []  # (point, back pointers) of the current chain
    cost = prev = None

    def close() -> None:  # back-track the chain from its cheapest end
        k = int(np.argmin(cost))
        for i, back in reversed(chain):
            s_i, d_i = cands[i]
            matched[i] = (float(s_i[k]), float(d_i[k]))
            k = int(back[k])

    for i in sorted(cands):
        s_i, d_i = cands[i]
        emission = 0.5 * (d_i / FIX_SIGMA_M) ** 2
        if prev is not None:
            gap = s_i[:, None] - cands[prev][0][None, :]  # (here, before)
            if road.closed:
                gap = (gap + length / 2) % length - length / 2
            step = np.abs(gap)
            plan = float(np.linalg.norm(xy[i] - xy[prev]))
            route = np.abs(step - plan) / ROUTE_BETA_M
            route[step > MAX_SPEED_MPS * max(t_s[i] - t_s[prev], resolution) + max_offset_m] = np.inf
            total = cost[None, :] + route
            back = np.argmin(total, axis=1)
            best = total[np.arange(len(s_i)), back]
            if np.isfinite(best).any():
                cost = best + emission
                chain.append((i, back))
                prev = i
                continue
            close()  # out of reach of every path so far: a new chain
        chain, cost, prev = [(i, np.zeros(len(s_i), dtype=int))], emission, i
    if chain:
        close()
    return matched


def _time_step(t_s: np.ndarray) -> float | None:
    """The smallest time step > 0 between consecutive fixes (None if they share one stamp)."""
    steps = np.diff(t_s)
    return float(steps[steps > 0].min()) if (steps > 0).any() else None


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
    """The rider's speed through a gate: the least-squares slope of s over t of the ride's
    on-road fixes within one time step (the run's smallest, > 0) of the run's first fix at
    or past it. At 1 Hz that is Δs/Δt over the fixes on either side; a file that stamps two fixes
    with one whole second (Redebus) gives its fixes over three stamps, where the fixes on
    either side of the gate may share one stamp or span 1.5 intervals in "one second"."""
    idx = np.arange(run.first, run.last + 1)
    idx = idx[np.isfinite(mapped.s_m[idx])]
    s, t = mapped.s_m[idx], mapped.t_s[idx]
    if not s[0] < gate_m <= s[-1]:
        raise ValueError(
            f"gate_speed: the run from s = {s[0]:.1f} to {s[-1]:.1f} m does not pass gate_m = {gate_m}"
        )
    step = _time_step(t)
    if step is None:
        raise ValueError(f"gate_speed: the fixes of the run through gate_m = {gate_m} share one time stamp")
    t_gate = t[int(np.argmax(s >= gate_m))]
    on = np.isfinite(mapped.s_m)
    near = on & (np.abs(mapped.t_s - t_gate) <= step * (1 + 1e-9))
    return float(np.polyfit(mapped.t_s[near], mapped.s_m[near], 1)[0])
