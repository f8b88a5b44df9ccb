"""Road builders from files, and the TUM 3D ribbon format (read and write).

Formats, told apart by extension and CSV header:

* centerline CSV ``x_m,y_m[,z_m][,w_tr_right_m,w_tr_left_m][,banking_rad]`` (TUMFTM
  racetrack-database and its 3D / banked variants; a leading ``#`` on the header is fine);
* 3D bounds CSV ``right_bound_x,right_bound_y,right_bound_z,left_bound_x,...`` (TUMRT);
* geographic or cartesian point CSV: ``lat``/``lon`` columns (``lat_deg``, ``latitude``,
  ...) or ``x``/``y`` columns, with an elevation column (``ele``, ``z_*``, ...);
* the smoothed ribbon CSV of TUM's 3D race-line tools (``s_m,x_m,...,theta_rad,mu_rad,
  phi_rad,...``), read as is, without smoothing;
* GPX tracks or routes, and KML LineStrings.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from descent_env.errors import RoadDataError, check_finite
from descent_env.files import atomic_path
from descent_env.road.fit import Smoothing, bank_from_bounds, fit_ribbon
from descent_env.road.geometry import project_to_polyline
from descent_env.road.ribbon import Road, SmoothingReport
from descent_env.road.text import read_text
from descent_env.road.track import Track, check_latlon, read_gpx, read_kml

DEFAULT_LANE_WIDTH_M = 3.0  # one lane of a mountain road, when a file gives no widths

#: Smoothing defaults per kind of source (half-gain wavelengths, m): survey-grade track
#: data need little; hand digitising and OSM some; 1 Hz GPS and the 90 m SRTM3 grid more.
SMOOTHING = {
    "track": Smoothing(horizontal_m=20.0, vertical_m=30.0, bank_m=30.0, width_m=20.0),
    "points": Smoothing(horizontal_m=15.0, vertical_m=400.0, bank_m=30.0, width_m=20.0),
    "kml": Smoothing(horizontal_m=20.0, vertical_m=60.0),
    "gpx": Smoothing(horizontal_m=20.0, vertical_m=150.0),
}

TUM_RIBBON_COLUMNS = (
    "s_m", "x_m", "y_m", "z_m", "theta_rad", "mu_rad", "phi_rad",
    "dtheta_radpm", "dmu_radpm", "dphi_radpm", "w_tr_right_m", "w_tr_left_m",
    "omega_x_radpm", "omega_y_radpm", "omega_z_radpm",
)  # fmt: skip
_LAT = ("lat", "lat_deg", "latitude")
_LON = ("lon", "lon_deg", "lng", "long", "longitude")
_X = ("x_m", "x", "x_east_m", "east_m", "x_east")
_Y = ("y_m", "y", "y_north_m", "north_m", "y_north")
_Z = ("z_m", "z", "ele", "ele_m", "elevation", "elevation_m", "alt", "alt_m", "altitude")


def read_csv_columns(path: str | Path) -> dict[str, np.ndarray]:
    """Numeric columns of a CSV with a header line, by lower-case name."""
    where = str(path)
    text = read_text(path)
    rows = [
        (i + 1, r)
        for i, r in enumerate(csv.reader(io.StringIO(text, newline="")))
        if r and "".join(r).strip()
    ]
    if not rows:
        raise RoadDataError(where, "file", "is empty")
    header = [h.strip().lstrip("#").strip().lower() for h in rows[0][1]]
    if all(_is_number(h) for h in header):
        raise RoadDataError(where, "header", "missing: the first line must name the columns (e.g. x_m,y_m)")
    data = rows[1:]
    if not data:
        raise RoadDataError(where, "rows", "header only, no data rows")
    cols: dict[str, list[float]] = {h: [] for h in header}
    for line, r in data:
        if len(r) != len(header):
            raise RoadDataError(where, f"line {line}", f"{len(r)} values for {len(header)} columns")
        for h, v in zip(header, r, strict=True):
            try:
                cols[h].append(float(v))
            except ValueError:
                raise RoadDataError(where, h, f"non-numeric value {v!r} at line {line}") from None
    out = {h: np.array(v) for h, v in cols.items()}
    for h, a in out.items():
        check_finite(a, where, h, lambda i: f"at line {data[i][0]}")
    return out


def road_from_file(
    path: str | Path,
    *,
    name: str | None = None,
    width_m: float | None = None,
    smoothing: Smoothing | None = None,
    spacing_m: float = 1.0,
    closed: bool | None = None,
) -> Road:
    """Build a road from any supported file (see the module docstring).

    ``width_m`` (total, centred) overrides missing widths (default one 3 m lane);
    ``closed`` None detects a loop from the end points.
    """
    path = Path(path)
    if path.is_dir():
        raise RoadDataError(str(path), "file", "is a folder, not a road file")
    if not path.is_file():
        raise RoadDataError(str(path), "file", "not found")
    name = name or path.stem
    suffix = path.suffix.lower()
    if suffix in (".gpx", ".kml"):
        track = read_gpx(path) if suffix == ".gpx" else read_kml(path)
        return road_from_track(
            track, name=name, width_m=width_m, smoothing=smoothing, spacing_m=spacing_m, closed=closed
        )
    cols = read_csv_columns(path)
    kw = dict(name=name, where=str(path), spacing_m=spacing_m, closed=closed)
    if "theta_rad" in cols and "mu_rad" in cols:
        return read_tum_ribbon_columns(cols, name=name, where=str(path))
    if "right_bound_x" in cols:
        return _road_from_bounds(cols, smoothing=smoothing or SMOOTHING["track"], **kw)
    if _pick(cols, _LAT) is not None and _pick(cols, _LON) is not None:
        return _road_from_points(
            cols, geographic=True, width_m=width_m, smoothing=smoothing or SMOOTHING["points"], **kw
        )
    if "w_tr_right_m" in cols or "w_tr_left_m" in cols or "banking_rad" in cols:
        return _road_from_centerline(cols, width_m=width_m, smoothing=smoothing or SMOOTHING["track"], **kw)
    if _pick(cols, _X) is not None:
        return _road_from_points(
            cols, geographic=False, width_m=width_m, smoothing=smoothing or SMOOTHING["points"], **kw
        )
    raise RoadDataError(str(path), "header", f"no known columns in {sorted(cols)}")


def road_from_track(
    track: Track,
    *,
    name: str,
    width_m: float | None = None,
    smoothing: Smoothing | None = None,
    spacing_m: float = 1.0,
    closed: bool | None = None,
) -> Road:
    """A road along a GPX/KML track: missing elevations interpolated, in time order,
    jumps refused, stationary fixes dropped."""
    kind = "kml" if track.source.lower().endswith(".kml") else "gpx"
    track = track.with_elevation_filled()
    if kind == "gpx":
        track = track.in_time_order()
        track.check_speeds()
        track = track.without_stationary()
    xyz = track.xyz()
    w = _half_width(width_m, track.source)
    return fit_ribbon(
        xyz,
        name=name,
        source=track.source,
        closed=_is_closed(xyz) if closed is None else closed,
        width_left_m=w,
        width_right_m=w,
        smoothing=smoothing or SMOOTHING[kind],
        spacing_m=spacing_m,
        notes=track.notes,
        origin_deg=track.origin_deg,
    )


def _road_from_centerline(cols, *, name, where, width_m, smoothing, spacing_m, closed) -> Road:
    x, y = _need(cols, _X, where, "x_m"), _need(cols, _Y, where, "y_m")
    z = _pick(cols, _Z)
    xyz = np.column_stack([x, y, np.zeros_like(x) if z is None else z])
    if "w_tr_right_m" in cols and "w_tr_left_m" in cols:
        wr, wl = cols["w_tr_right_m"], cols["w_tr_left_m"]
    elif "w_tr_right_m" in cols or "w_tr_left_m" in cols:
        given, missing = (
            ("w_tr_right_m", "w_tr_left_m") if "w_tr_right_m" in cols else ("w_tr_left_m", "w_tr_right_m")
        )
        raise RoadDataError(where, missing, f"column missing while {given} is given: give both widths")
    else:
        wr = wl = _half_width(width_m, where)
    bank = cols.get("banking_rad", cols.get("bank_rad"))
    return _fit(
        xyz, bank, wl, wr, name=name, where=where, smoothing=smoothing, spacing_m=spacing_m, closed=closed
    )


def _road_from_points(cols, *, geographic, name, where, width_m, smoothing, spacing_m, closed) -> Road:
    if geographic:
        from descent_env.road.geodesy import latlon_to_local

        lat, lon = _pick(cols, _LAT), _pick(cols, _LON)
        check_latlon(lat, lon, where, "lat/lon")
        x, y = latlon_to_local(lat, lon, lat[0], lon[0])
        origin = (float(lat[0]), float(lon[0]))
    else:
        x, y = _need(cols, _X, where, "x_m"), _need(cols, _Y, where, "y_m")
        origin = None
    z = _pick(cols, _Z)
    if z is None:
        z = next((v for k, v in cols.items() if k.startswith(("z_", "ele", "alt"))), None)
    xyz = np.column_stack([x, y, np.zeros_like(x) if z is None else z])
    w = _half_width(width_m, where)
    return _fit(
        xyz,
        None,
        w,
        w,
        name=name,
        where=where,
        smoothing=smoothing,
        spacing_m=spacing_m,
        closed=closed,
        origin_deg=origin,
    )


def _road_from_bounds(cols, *, name, where, smoothing, spacing_m, closed) -> Road:
    keys = [f"{side}_bound_{c}" for side in ("right", "left") for c in "xyz"]
    missing = [k for k in keys if k not in cols]
    if missing:
        raise RoadDataError(where, missing[0], "column missing from the bounds file")
    right = np.column_stack([cols[k] for k in keys[:3]])
    left = np.column_stack([cols[k] for k in keys[3:]])
    is_closed = _is_closed(0.5 * (left + right)) if closed is None else closed
    if is_closed and np.allclose(left[0], left[-1]) and np.allclose(right[0], right[-1]):
        left, right = left[:-1], right[:-1]
    centre = 0.5 * (left + right)
    # a first fit of the centerline gives the tangent for the bank and the widths
    first = fit_ribbon(
        centre, name=name, source=where, closed=is_closed, smoothing=smoothing, spacing_m=spacing_m
    )
    j, t, _ = project_to_polyline(centre, np.column_stack([first.x_m, first.y_m, first.z_m]))
    s_in = first.s_m[j] + t * first.spacing_m
    heading, pitch = first.interp(s_in, "heading_rad"), first.interp(s_in, "pitch_rad")
    bank = bank_from_bounds(left, right, heading, pitch)
    half = 0.5 * np.linalg.norm(left - right, axis=1)
    return _fit(
        centre,
        bank,
        half,
        half,
        name=name,
        where=where,
        smoothing=smoothing,
        spacing_m=spacing_m,
        closed=is_closed,
    )


def _fit(xyz, bank, wl, wr, *, name, where, smoothing, spacing_m, closed, origin_deg=None) -> Road:
    return fit_ribbon(
        xyz,
        name=name,
        source=where,
        closed=_is_closed(xyz) if closed is None else closed,
        bank_rad=bank,
        width_left_m=wl,
        width_right_m=wr,
        smoothing=smoothing,
        spacing_m=spacing_m,
        origin_deg=origin_deg,
    )


# ---------------------------------------------------------------------- TUM 3D ribbon
def read_tum_ribbon(path: str | Path, name: str | None = None) -> Road:
    """Read a smoothed ribbon CSV of TUM's 3D race-line tools as is (no smoothing)."""
    return read_tum_ribbon_columns(read_csv_columns(path), name=name or Path(path).stem, where=str(path))


def read_tum_ribbon_columns(cols: dict[str, np.ndarray], *, name: str, where: str) -> Road:
    missing = [c for c in TUM_RIBBON_COLUMNS[:12] if c not in cols]
    if missing:
        raise RoadDataError(where, missing[0], "column missing from the TUM ribbon file")
    if (cols["w_tr_right_m"] > 0).any():
        i = int(np.argmax(cols["w_tr_right_m"] > 0))
        raise RoadDataError(
            where,
            "w_tr_right_m",
            f"must be <= 0 (right of the line), got {cols['w_tr_right_m'][i]} at row {i}",
        )
    xyz = np.column_stack([cols["x_m"], cols["y_m"], cols["z_m"]])
    closed = bool(np.linalg.norm(xyz[-1] - xyz[0]) < 1e-3)
    return Road(
        name=name,
        s_m=cols["s_m"] - cols["s_m"][0],
        x_m=cols["x_m"],
        y_m=cols["y_m"],
        z_m=cols["z_m"],
        heading_rad=np.unwrap(cols["theta_rad"]),
        pitch_rad=cols["mu_rad"],
        bank_rad=cols["phi_rad"],
        dheading_radpm=cols["dtheta_radpm"],
        dpitch_radpm=cols["dmu_radpm"],
        dbank_radpm=cols["dphi_radpm"],
        width_left_m=cols["w_tr_left_m"],
        width_right_m=-cols["w_tr_right_m"],
        closed=closed,
        smoothing=SmoothingReport.exact(len(xyz), "read as is (TUM 3D ribbon)"),
        source=where,
    )


def write_tum_ribbon(road: Road, path: str | Path) -> None:
    """Write ``road`` in the TUM 3D ribbon CSV format (right width negative), atomically."""
    table = np.column_stack([
        road.s_m, road.x_m, road.y_m, road.z_m, road.heading_rad, road.pitch_rad, road.bank_rad,
        road.dheading_radpm, road.dpitch_radpm, road.dbank_radpm, -road.width_right_m,
        road.width_left_m, road.omega_x, road.omega_y, road.omega_z,
    ])  # fmt: skip
    with atomic_path(path) as tmp:
        np.savetxt(tmp, table, delimiter=",", header=",".join(TUM_RIBBON_COLUMNS), comments="", fmt="%.9g")


# ---------------------------------------------------------------------- helpers
def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _pick(cols: dict[str, np.ndarray], names: tuple[str, ...]) -> np.ndarray | None:
    return next((cols[n] for n in names if n in cols), None)


def _need(cols: dict[str, np.ndarray], names: tuple[str, ...], where: str, field: str) -> np.ndarray:
    a = _pick(cols, names)
    if a is None:
        raise RoadDataError(where, field, f"column missing (have {sorted(cols)})")
    return a


def _half_width(width_m: float | None, where: str) -> float:
    w = DEFAULT_LANE_WIDTH_M if width_m is None else float(width_m)
    if not (np.isfinite(w) and w > 0):
        raise RoadDataError(where, "width_m", f"must be > 0, got {width_m}")
    return 0.5 * w


def _is_closed(xyz: np.ndarray) -> bool:
    """A loop: the ends meet within 1.5 median steps and the line is much longer."""
    if len(xyz) < 4:
        return False
    step = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
    gap = np.linalg.norm(xyz[-1] - xyz[0])
    return bool(gap <= 1.5 * np.median(step) and step.sum() > 20 * max(gap, 1e-9))


def road_with_elevation(
    line: Track,
    fixes: Track,
    *,
    name: str,
    width_m: float | None = None,
    max_offset_m: float = 8.0,
    bin_m: float = 2.0,
    smoothing: Smoothing | None = None,
) -> Road:
    """A road along ``line`` (e.g. a hand-digitised KML without elevation) whose
    elevation comes from the fixes of recorded rides over it (``fixes``, e.g. a GPX).

    The fixes within ``max_offset_m`` of the line (in plan) are binned along s; the bin
    medians (robust to a rider's pauses and GPS spikes) are smoothed into z(s).
    """
    from scipy.interpolate import make_smoothing_spline

    smoothing = smoothing or SMOOTHING["kml"]
    flat = road_from_track(line, name=name, width_m=width_m, smoothing=smoothing)
    if not fixes.has_elevation:
        raise RoadDataError(fixes.source, "ele", "the fixes have no elevation")
    origin = line.origin_deg
    plan = np.column_stack([flat.x_m, flat.y_m])
    j, t, d = project_to_polyline(fixes.xyz(origin)[:, :2], plan)
    near = d <= max_offset_m
    if near.sum() < 10:
        raise RoadDataError(
            fixes.source, "points", f"only {near.sum()} fixes within {max_offset_m} m of {line.source}"
        )
    s_fix = flat.s_m[j[near]] + t[near] * flat.spacing_m
    z_fix = fixes.ele_m[near]
    edges = np.arange(0.0, flat.length_m + bin_m, bin_m)
    k = np.clip(np.digitize(s_fix, edges) - 1, 0, len(edges) - 2)
    filled = np.unique(k)
    s_bin = 0.5 * (edges[filled] + edges[filled + 1])
    z_bin = np.array([np.median(z_fix[k == b]) for b in filled])
    count = np.array([np.sum(k == b) for b in filled], dtype=float)
    z_of_s = make_smoothing_spline(
        s_bin, z_bin, w=count / count.mean() * bin_m, lam=(smoothing.vertical_m / (2 * np.pi)) ** 4
    )
    line_xyz = line.xyz()
    j, t, _ = project_to_polyline(line_xyz[:, :2], plan)
    line_xyz[:, 2] = z_of_s(flat.s_m[j] + t * flat.spacing_m)
    w = _half_width(width_m, line.source)
    notes = (*line.notes, f"elevation from {near.sum()} fixes of {fixes.source} within {max_offset_m:g} m")
    return fit_ribbon(
        line_xyz,
        name=name,
        source=line.source,
        width_left_m=w,
        width_right_m=w,
        smoothing=smoothing,
        notes=notes,
        origin_deg=line.origin_deg,
    )
