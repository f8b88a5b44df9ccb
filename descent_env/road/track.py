"""Recorded or digitised point sequences (GPX tracks/routes, KML LineStrings).

A :class:`Track` holds the raw points with their timestamps (when present) and their
local east-north coordinates; road builders and ride analysis start from it.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from descent_env.errors import RoadDataError
from descent_env.files import write_atomic
from descent_env.road.geodesy import latlon_to_local
from descent_env.road.text import read_text

MAX_ELEVATION_FILL_M = 200.0  # missing elevations interpolated over at most this (horizontal)
MAX_SPEED_MPS = 50.0  # no cyclist between two fixes: faster means a jump, a gap or shuffled times


@dataclass(frozen=True, eq=False)
class Track:
    """Points in file (or time) order. ``time_s`` is seconds since the first fix of the
    file's time base (NaN where absent); ``ele_m`` is NaN where absent."""

    source: str
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    ele_m: np.ndarray
    time_s: np.ndarray
    origin_deg: tuple[float, float]
    notes: tuple[str, ...] = ()

    @property
    def n_points(self) -> int:
        return int(self.lat_deg.size)

    @property
    def has_time(self) -> bool:
        return bool(np.isfinite(self.time_s).all())

    @property
    def has_elevation(self) -> bool:
        return bool(np.isfinite(self.ele_m).all())

    def xyz(self, origin_deg: tuple[float, float] | None = None) -> np.ndarray:
        """Local east, north, elevation (m) from ``origin_deg`` (default the track's own),
        shape (n, 3); z = 0 where no elevation."""
        x, y = latlon_to_local(self.lat_deg, self.lon_deg, *(origin_deg or self.origin_deg))
        z = np.where(np.isfinite(self.ele_m), self.ele_m, 0.0)
        return np.column_stack([x, y, z])

    def select(self, index: np.ndarray, note: str | None = None) -> Track:
        return replace(
            self,
            lat_deg=self.lat_deg[index],
            lon_deg=self.lon_deg[index],
            ele_m=self.ele_m[index],
            time_s=self.time_s[index],
            notes=self.notes if note is None else (*self.notes, note),
        )

    def in_time_order(self) -> Track:
        """The points sorted by timestamp when the file has them out of order."""
        if not self.has_time:
            return self
        back = int(np.sum(np.diff(self.time_s) < 0))
        if back == 0:
            return self
        order = np.argsort(self.time_s, kind="stable")
        return self.select(
            order, f"points were out of time order ({back} backward time steps); sorted by timestamp"
        )

    def with_elevation_filled(self, max_gap_m: float = MAX_ELEVATION_FILL_M) -> Track:
        """Missing (or NaN) elevations interpolated along the track from their neighbours;
        a stretch without elevation longer than ``max_gap_m`` is refused, named. A track
        with no elevation at all stays as it is (a flat road, see :meth:`xyz`)."""
        ok = np.isfinite(self.ele_m)
        if ok.all() or not ok.any():
            return self
        plan = np.diff(self.xyz()[:, :2], axis=0)
        d = np.concatenate([[0.0], np.cumsum(np.hypot(*plan.T))])
        good = np.flatnonzero(ok)
        for i in np.flatnonzero(~ok & np.r_[True, ok[:-1]]):  # the first point of each missing run
            j = i + int(np.argmax(ok[i:])) if ok[i:].any() else len(ok)
            before, after = good[good < i], good[good >= j]
            span = (d[after[0]] if after.size else d[-1]) - (d[before[-1]] if before.size else d[0])
            if span > max_gap_m:
                raise RoadDataError(
                    self.source, "ele", f"no elevation at points {i}..{j - 1} (from lat "
                    f"{self.lat_deg[i]:.6f}, lon {self.lon_deg[i]:.6f}) over {span:.0f} m: too long to "
                    f"interpolate (at most {max_gap_m:g} m)",
                )  # fmt: skip
        ele = np.interp(d, d[ok], self.ele_m[ok])
        note = f"elevation missing at {int((~ok).sum())} points: interpolated from their neighbours"
        return replace(self, ele_m=ele, notes=(*self.notes, note))

    def check_speeds(self, max_speed_mps: float = MAX_SPEED_MPS, min_step_m: float = 50.0) -> None:
        """Refuse a timed track whose fixes jump: a step of more than ``min_step_m`` at
        more than ``max_speed_mps`` (a gap in the recording, two rides joined, or
        timestamps that do not follow the points)."""
        if (
            not self.has_time or self.n_points < 2 or np.ptp(self.time_s) == 0
        ):  # (one stamp for all: no times)
            return
        step = np.hypot(*np.diff(self.xyz()[:, :2], axis=0).T)
        dt = np.diff(self.time_s)
        fast = (step > min_step_m) & (step > max_speed_mps * np.maximum(dt, 0.0))
        if fast.any():
            i = int(np.argmax(fast))
            raise RoadDataError(
                self.source, "time", f"fixes {i} and {i + 1} are {step[i]:.0f} m apart in {dt[i]:g} s "
                f"(over {max_speed_mps:g} m/s): a gap, two rides joined, or timestamps out of order; "
                "split the file there",
            )  # fmt: skip

    def without_stationary(self, min_step_m: float = 1.0) -> Track:
        """Drop fixes closer than ``min_step_m`` (horizontally) to the last kept fix:
        pauses and GPS jitter at standstill, which a road centerline cannot contain."""
        xyz = self.xyz()
        keep = [0]
        for i in range(1, len(xyz)):
            if np.hypot(*(xyz[i, :2] - xyz[keep[-1], :2])) >= min_step_m:
                keep.append(i)
        dropped = self.n_points - len(keep)
        if dropped == 0:
            return self
        return self.select(np.array(keep), f"dropped {dropped} stationary fixes (< {min_step_m:g} m)")

    def descent_part(self, tolerance_m: float = 2.0, smoothing_points: int = 15) -> Track:
        """The longest descent: from the highest point to the lowest point after it, on a
        moving-median elevation, trimmed to where the descent starts and ends
        (``tolerance_m`` below the top, above the bottom)."""
        if not self.has_elevation:
            raise RoadDataError(self.source, "ele", "no elevation: cannot find the descent")
        z = _moving_median(self.ele_m, smoothing_points)
        drop = np.maximum.accumulate(z) - z  # best drop ending at each point
        j = int(np.argmax(drop))
        i = int(np.argmax(z[: j + 1]))
        if drop[j] <= 2 * tolerance_m:
            raise RoadDataError(self.source, "ele", f"no descent found (largest drop {drop[j]:.1f} m)")
        i = i + int(np.argmax(z[i : j + 1] < z[i] - tolerance_m)) - 1
        j = i + int(np.argmax(z[i : j + 1] <= z[j] + tolerance_m))
        return self.select(
            np.arange(i, j + 1),
            f"descent part: points {i}..{j} of {self.n_points}, {z[i] - z[j]:.0f} m drop",
        )


def read_gpx(path: str | Path) -> Track:
    """Every track point of every track and segment (or, with no track, every route
    point), in file order."""
    import gpxpy
    import gpxpy.gpx

    path = Path(path)
    where = str(path)
    text = read_text(path, xml=True)
    if not text.strip():
        raise RoadDataError(where, "file", "is empty")
    try:
        gpx = gpxpy.parse(text)
    except gpxpy.gpx.GPXException as e:
        raise RoadDataError(where, "gpx", f"not a valid GPX file ({e})") from None
    points = [p for t in gpx.tracks for seg in t.segments for p in seg.points]
    kind = "trkpt"
    if not points:
        points = [p for r in gpx.routes for p in r.points]
        kind = "rtept"
    if not points:
        raise RoadDataError(where, "trk", "no track or route points in the GPX file")
    lat = np.array([p.latitude for p in points], dtype=float)
    lon = np.array([p.longitude for p in points], dtype=float)
    ele = np.array([np.nan if p.elevation is None else p.elevation for p in points], dtype=float)
    stamps = [p.time for p in points]
    if all(t is not None for t in stamps):
        epoch = np.array([t.timestamp() for t in stamps])
        time = epoch - epoch.min()
    else:
        time = np.full(len(points), np.nan)
    check_latlon(lat, lon, where, kind)
    notes = [] if np.isfinite(ele).all() else ["some points have no elevation"]
    return Track(where, lat, lon, ele, time, (float(lat[0]), float(lon[0])), tuple(notes))


def read_fit(path: str | Path) -> Track:
    """The ``record`` messages of a FIT activity (Garmin, Wahoo, ...) that carry a position,
    in file order: latitude/longitude from semicircles, (enhanced) altitude, timestamps."""
    import fitdecode

    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise RoadDataError(where, "file", "cannot be read (no such file)")
    lat, lon, ele, stamps = [], [], [], []
    try:
        with fitdecode.FitReader(str(path), check_crc=fitdecode.CrcCheck.RAISE,
                                 error_handling=fitdecode.ErrorHandling.RAISE) as fit:  # fmt: skip
            for frame in fit:
                if not (isinstance(frame, fitdecode.FitDataMessage) and frame.name == "record"):
                    continue
                values = {f.name: f.value for f in frame.fields}
                if values.get("position_lat") is None or values.get("position_long") is None:
                    continue  # a record without a fix (indoors, before the first fix)
                lat.append(values["position_lat"] * 180.0 / 2**31)
                lon.append(values["position_long"] * 180.0 / 2**31)
                alt = values.get("enhanced_altitude", values.get("altitude"))
                ele.append(np.nan if alt is None else float(alt))
                t = values.get("timestamp")
                stamps.append(np.nan if t is None else t.timestamp())
    except fitdecode.FitError as e:
        raise RoadDataError(where, "fit", f"not a valid FIT file ({e})") from None
    if not lat:
        raise RoadDataError(where, "record", "no record with a position in the FIT file")
    time = np.asarray(stamps, dtype=float)
    if np.isfinite(time).all():
        time = time - time.min()
    else:
        time = np.full(len(lat), np.nan)
    lat_a, lon_a = np.asarray(lat), np.asarray(lon)
    check_latlon(lat_a, lon_a, where, "record")
    return Track(where, lat_a, lon_a, np.asarray(ele), time, (float(lat_a[0]), float(lon_a[0])))


def read_ride(path: str | Path) -> Track:
    """A recorded ride: GPX, or FIT by its extension."""
    return read_fit(path) if Path(path).suffix.lower() == ".fit" else read_gpx(path)


def write_gpx(track: Track, path: str | Path, start_utc: str = "2026-01-01T00:00:00+00:00") -> Path:
    """``track`` as a GPX 1.1 track (times from ``start_utc`` where the track has them),
    readable back by :func:`read_gpx`: for synthetic rides and exports."""
    from datetime import datetime, timedelta

    import gpxpy.gpx

    t0 = datetime.fromisoformat(start_utc)
    segment = gpxpy.gpx.GPXTrackSegment()
    for lat, lon, ele, t in zip(track.lat_deg, track.lon_deg, track.ele_m, track.time_s, strict=True):
        segment.points.append(gpxpy.gpx.GPXTrackPoint(
            float(lat), float(lon), None if np.isnan(ele) else float(ele),
            None if np.isnan(t) else t0 + timedelta(seconds=float(t)),
        ))  # fmt: skip
    gpx = gpxpy.gpx.GPX()
    gpx.tracks.append(gpxpy.gpx.GPXTrack())
    gpx.tracks[0].segments.append(segment)
    return write_atomic(path, gpx.to_xml(version="1.1"))


def read_kml(path: str | Path) -> Track:
    """The longest LineString of a KML file (lon,lat[,alt] tuples). All-zero altitudes,
    the default of hand digitising, are read as no elevation."""
    path = Path(path)
    where = str(path)
    try:
        root = ET.fromstring(read_text(path, xml=True))
    except ET.ParseError as e:
        raise RoadDataError(where, "kml", f"not valid XML ({e})") from None
    lines = []
    for el in root.iter():
        if el.tag.rsplit("}", 1)[-1] == "LineString":
            coords = next((c for c in el if c.tag.rsplit("}", 1)[-1] == "coordinates"), None)
            if coords is not None and coords.text and coords.text.strip():
                lines.append(coords.text.split())
    if not lines:
        raise RoadDataError(where, "LineString", "no LineString with coordinates in the KML file")
    tuples = max(lines, key=len)
    try:
        values = [[float(v) for v in t.split(",")] for t in tuples]
    except ValueError:
        raise RoadDataError(where, "coordinates", "values must be lon,lat[,alt] numbers") from None
    lon = np.array([v[0] for v in values])
    lat = np.array([v[1] if len(v) > 1 else np.nan for v in values])
    ele = np.array([v[2] if len(v) > 2 else np.nan for v in values])
    notes = [f"longest of {len(lines)} LineStrings"] if len(lines) > 1 else []
    if np.all(np.nan_to_num(ele) == 0):  # (mixed 2D and 3D tuples: the 2D ones have no elevation)
        ele = np.full_like(lon, np.nan)
        notes.append("no elevation in the KML (altitudes absent or all 0)")
    check_latlon(lat, lon, where, "coordinates")
    time = np.full(lon.size, np.nan)
    return Track(where, lat, lon, ele, time, (float(lat[0]), float(lon[0])), tuple(notes))


def check_latlon(lat: np.ndarray, lon: np.ndarray, where: str, field: str) -> None:
    bad = ~(np.isfinite(lat) & np.isfinite(lon) & (np.abs(lat) <= 90) & (np.abs(lon) <= 180))
    if bad.any():
        i = int(np.argmax(bad))
        raise RoadDataError(where, field, f"invalid latitude/longitude ({lat[i]}, {lon[i]}) at point {i}")


def _moving_median(z: np.ndarray, width: int) -> np.ndarray:
    if len(z) < width:
        return z.copy()
    from scipy.ndimage import median_filter

    return median_filter(z, size=width, mode="nearest")
