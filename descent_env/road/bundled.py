"""Bundled roads, by name, and ``load_road`` for a name or a file path.

Every bundled road is oriented downhill (s grows as the road descends). The raw data and
their licences lie in ``descent_env/data/roads`` (see ``LICENSES.md`` there).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from descent_env.errors import RoadDataError
from descent_env.road.files import road_from_file, road_from_track, road_with_elevation
from descent_env.road.ribbon import Road
from descent_env.road.synthetic import l218_like
from descent_env.road.track import read_gpx, read_kml

DATA_DIR = Path(__file__).resolve().parents[1] / "data" / "roads"
TRACKS_DIR = DATA_DIR.parent / "tracks"


@dataclass(frozen=True)
class BundledRoad:
    name: str
    description: str
    licence: str
    build: Callable[[], Road]


def _downhill(road: Road) -> Road:
    return road.reversed() if road.drop_m < 0 else road


def _redebus() -> Road:
    line = read_kml(DATA_DIR / "redebus_midline.kml")
    rides = read_gpx(DATA_DIR / "redebus_repeated_runs.gpx")
    road = road_with_elevation(line, rides, name="redebus", width_m=REDEBUS_WIDTH_M)
    return _downhill(road)


def _sa_calobra() -> Road:
    ride = read_gpx(DATA_DIR / "sa_calobra_ride.gpx").in_time_order().descent_part()
    return road_from_track(ride, name="sa-calobra")


def _arcalis() -> Road:
    road = road_from_file(DATA_DIR / "arcalis_cg3_descent_osm_srtm3.csv", name="arcalis", width_m=6.0)
    return _downhill(road)


def _mount_panorama() -> Road:
    # the circuit's one long descent: from its summit (Skyline) down the Esses, the Dipper,
    # Forrest's Elbow and Conrod Straight to its lowest point before Murray's Corner
    lap = road_from_file(TRACKS_DIR / "mount_panorama_bounds_3d.csv", name="mount-panorama-lap")
    top = int(np.argmax(lap.z_m))
    bottom = top + int(np.argmin(lap.z_m[top:]))
    return lap.section(lap.s_m[top], lap.s_m[bottom], name="mount-panorama")


#: The Passo Redebus road is a narrow two-lane pass road; the source gives no width, so
#: 5 m (two 2.5 m lanes about the digitised midline) is our estimate.
REDEBUS_WIDTH_M = 5.0

BUNDLED: dict[str, BundledRoad] = {
    r.name: r
    for r in (
        BundledRoad(
            "l218-like",
            "synthetic stand-in for the thesis's L218 descent: 1.85 km, ~5 %, "
            "20 m right hairpin at s ≈ 1,480 m, 6.6 m wide",
            "generated (MIT, this project)",
            l218_like,
        ),
        BundledRoad(
            "redebus",
            "Passo Redebus (Trentino, IT): hand-digitised midline, elevation from a rider's "
            "repeated runs; 5 m wide (estimate)",
            "MIT, (c) 2021 A. Zignoli (andreazignoli/drone_footage)",
            _redebus,
        ),
        BundledRoad(
            "sa-calobra",
            "Sa Calobra (Ma-2141, Mallorca): the descent part of a recorded ride, in time order; "
            "one 3 m lane about the GPS track",
            "MIT, (c) Markus Mueller (mmllr/GPXKit)",
            _sa_calobra,
        ),
        BundledRoad(
            "arcalis",
            "Ordino-Arcalis (CG-3, Andorra) as a descent: OpenStreetMap centerline, "
            "SRTM3 elevation; two 3 m lanes",
            "ODbL 1.0, (c) OpenStreetMap contributors; SRTM3 (NASA, public domain)",
            _arcalis,
        ),
        BundledRoad(
            "mount-panorama",
            "Mount Panorama (Bathurst, AU) from its summit to its lowest point: 3.2 km, 175 m "
            "down the Esses, the Dipper and Conrod Straight; surveyed 3D bounds (bank, widths)",
            "LGPL-3.0, (c) TUM Institute of Automotive Technology (TUMRT/online_3D_racing_line_planning)",
            _mount_panorama,
        ),
    )
}


@lru_cache(maxsize=16)
def _bundled(name: str) -> Road:
    return BUNDLED[name].build()


def load_road(name_or_path: str | Path, **file_options) -> Road:
    """A bundled road by name (see :data:`BUNDLED`), or a road built from a file
    (options as :func:`descent_env.road.files.road_from_file`)."""
    key = str(name_or_path)
    if key in BUNDLED:
        if file_options:
            raise ValueError(f"bundled road {key!r} takes no file options ({sorted(file_options)})")
        return _bundled(key)
    path = Path(key)
    if path.suffix or path.exists():
        return road_from_file(path, **file_options)
    raise RoadDataError(key, "road", f"neither a bundled road ({', '.join(BUNDLED)}) nor a file")
