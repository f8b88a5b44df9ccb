"""Real roads and rides, bundled with the package (``descent_env/data``): every file loads,
and the figures agree with independent computations (haversine lengths, raw drops, the
data's own documentation). Only TUM's smoothed Mount Panorama ribbon (GPL-3.0: it cannot
be bundled) is read from ../shared/data, and its two tests skip, saying so, without it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import descent_env
from descent_env.road.bundled import load_road
from descent_env.road.compare import compare_roads
from descent_env.road.files import read_csv_columns, read_tum_ribbon, road_from_file
from descent_env.road.track import read_gpx

DATA = Path(descent_env.__file__).parent / "data"
#: where each of the shared data's files lies in the package (the rides beside their roads)
BUNDLED_AS = {
    "roads/arcalis_cg3_descent_osm_srtm3.csv": "roads/arcalis_cg3_descent_osm_srtm3.csv",
    "roads/redebus_midline.kml": "roads/redebus_midline.kml",
    "tracks/mount_panorama_bounds_3d.csv": "tracks/mount_panorama_bounds_3d.csv",
    "tracks/Spa.csv": "tracks/Spa.csv",
    "tracks/Nuerburgring.csv": "tracks/Nuerburgring.csv",
    "tracks/lvms_centerline_banking.csv": "tracks/lvms_centerline_banking.csv",
    "rides/redebus_repeated_runs.gpx": "roads/redebus_repeated_runs.gpx",
    "rides/sa_calobra_ride.gpx": "roads/sa_calobra_ride.gpx",
}
FILES = [
    "roads/arcalis_cg3_descent_osm_srtm3.csv",
    "roads/redebus_midline.kml",
    "tracks/mount_panorama_bounds_3d.csv",
    "tracks/Spa.csv",
    "tracks/Nuerburgring.csv",
    "tracks/lvms_centerline_banking.csv",
    "rides/redebus_repeated_runs.gpx",
    "rides/sa_calobra_ride.gpx",
    "reference/mount_panorama_3d_smoothed_tum.csv",
]


def _haversine_m(lat_deg: np.ndarray, lon_deg: np.ndarray) -> np.ndarray:
    lat, lon = np.deg2rad(lat_deg), np.deg2rad(lon_deg)
    a = np.sin(np.diff(lat) / 2) ** 2 + np.cos(lat[1:]) * np.cos(lat[:-1]) * np.sin(np.diff(lon) / 2) ** 2
    return 2 * 6_371_008.8 * np.arcsin(np.sqrt(a))


def test_every_bundled_file_loads() -> None:
    for name in BUNDLED_AS.values():
        road = road_from_file(DATA / name)
        assert road.length_m > 200, name
        assert road.smoothing.max_plan_m < 10.0, name


def test_the_bundled_files_are_the_shared_data(shared_data: Path) -> None:
    """Bundled unchanged: every shared file is bundled (but the GPL reference), byte for byte."""
    present = sorted(
        str(p.relative_to(shared_data))
        for p in shared_data.glob("*/*")
        if p.suffix in (".csv", ".gpx", ".kml")
    )
    assert present == sorted(FILES), "update FILES when the shared data change"
    for shared, bundled in BUNDLED_AS.items():
        assert (shared_data / shared).read_bytes() == (DATA / bundled).read_bytes(), shared


def test_arcalis_length_drop_and_no_dem_spike() -> None:
    path = DATA / "roads/arcalis_cg3_descent_osm_srtm3.csv"
    cols = read_csv_columns(path)
    plan = _haversine_m(cols["lat_deg"], cols["lon_deg"])
    raw_3d = np.sqrt(plan**2 + np.diff(cols["z_srtm3_m"]) ** 2).sum()
    road = load_road("arcalis")
    # the spherical haversine is within ~0.3 % of WGS84 distances at 42.6° N
    assert road.length_m == pytest.approx(raw_3d, rel=0.005)
    assert road.drop_m == pytest.approx(cols["z_srtm3_m"][0] - cols["z_srtm3_m"][-1], abs=3.0)
    # the raw DEM profile has a ≥ 18 % spike over 100 m; the smoothed road does not
    s = np.concatenate([[0.0], np.cumsum(plan)])
    z = cols["z_srtm3_m"]
    inner = s + 100 < s[-1]
    raw_grade = (z[inner] - np.interp(s[inner] + 100, s, z)) / 100
    assert raw_grade.max() > 0.18
    assert road.max_grade < 0.15
    assert road.mean_grade == pytest.approx(0.052, abs=0.002)
    assert road.smoothing.rms_plan_m < 0.1  # OSM geometry kept; the elevation is what moves


def test_sa_calobra_out_of_order_is_put_right() -> None:
    raw = read_gpx(DATA / "roads/sa_calobra_ride.gpx")
    assert (np.diff(raw.time_s) < 0).sum() == 1
    ordered = raw.in_time_order()
    assert (np.diff(ordered.time_s) >= 0).all()
    assert any("out of time order" in n for n in ordered.notes)
    descent = ordered.descent_part()
    assert descent.time_s[-1] - descent.time_s[0] == pytest.approx(961, abs=15)
    road = load_road("sa-calobra")
    assert road.length_m == pytest.approx(9890, rel=0.015)
    assert road.drop_m == pytest.approx(718 - 45, abs=10)
    assert any("out of time order" in n for n in road.notes)


def test_redebus_course() -> None:
    road = load_road("redebus")
    assert road.length_m == pytest.approx(220, abs=3)
    assert road.drop_m == pytest.approx(15, abs=2)  # ≈ 7 % over the 200 m course
    assert 8.0 < road.min_radius_m < 13.0  # two tight ~170° bends, ≈ 11 m
    rides = read_gpx(DATA / "roads/redebus_repeated_runs.gpx")
    assert rides.n_points == 3743 and rides.has_time


def test_mount_panorama_bounds() -> None:
    road = road_from_file(DATA / "tracks/mount_panorama_bounds_3d.csv")
    assert road.closed
    assert road.length_m == pytest.approx(6250, rel=0.005)
    assert road.z_m.min() == pytest.approx(-8.6, abs=1.0)
    assert road.z_m.max() == pytest.approx(166.8, abs=1.0)
    assert road.width_m.min() == pytest.approx(6.7, abs=0.3)
    assert road.width_m.max() == pytest.approx(14.8, abs=0.3)
    # the descent Skyline → Forrest's Elbow: ≈ 138 m over 1.48 km
    n = int(1480 / road.spacing_m)
    assert (road.z_m[:-n] - road.z_m[n:]).max() == pytest.approx(138, abs=6)


def test_mount_panorama_against_tum_smoothed_ribbon(shared_data: Path) -> None:
    """Our fit of the raw bounds against TUM's own smoothed ribbon of the same bounds.

    Elevation, pitch and bank agree closely. Ω_z differs more (RMS ≈ 1/3 of its own RMS
    of 0.0078 1/m): TUM fit their reference line with a stronger curvature penalty and
    let it move off the bounds' midpoint (up to 2.4 m, see ``offset``), so in corners the
    two lines, and their curvatures, are not the same line.
    """
    ours = road_from_file(DATA / "tracks/mount_panorama_bounds_3d.csv")
    tum = read_tum_ribbon(shared_data / "reference/mount_panorama_3d_smoothed_tum.csv")
    d = compare_roads(ours, tum)
    assert abs(d["length_diff_m"]) < 1.0
    assert d["z_rms_m"] < 0.03
    assert d["pitch_rms_rad"] < 0.003
    assert d["bank_rms_rad"] < 0.004
    assert d["omega_z_rms_1pm"] < 0.0035
    assert d["width_rms_m"] < 0.1
    assert d["offset_rms_m"] < 0.5


def test_tum_angles_match_their_own_rates(shared_data: Path) -> None:
    """The Ω formulas (DESIGN §2) reproduce the omega columns of TUM's file."""
    tum = read_tum_ribbon(shared_data / "reference/mount_panorama_3d_smoothed_tum.csv")
    cols = read_csv_columns(shared_data / "reference/mount_panorama_3d_smoothed_tum.csv")
    for ax in "xyz":
        np.testing.assert_allclose(getattr(tum, f"omega_{ax}"), cols[f"omega_{ax}_radpm"], atol=2e-6)


def test_lvms_banking_raises_the_outside() -> None:
    road = road_from_file(DATA / "tracks/lvms_centerline_banking.csv")
    turn = np.abs(road.omega_z) > 0.003
    assert (np.sign(road.bank_rad[turn]) == -np.sign(road.omega_z[turn])).all()
    assert np.rad2deg(road.bank_rad.min()) == pytest.approx(-20, abs=0.5)
    assert np.rad2deg(road.bank_rad.max()) == pytest.approx(-6, abs=0.5)


@pytest.mark.parametrize(("name", "km"), [("Spa.csv", 7.00), ("Nuerburgring.csv", 5.14)])
def test_circuits(name: str, km: float) -> None:
    road = road_from_file(DATA / "tracks" / name)
    assert road.closed
    assert road.length_m / 1000 == pytest.approx(km, rel=0.005)
    assert road.heading_rad[-1] - road.heading_rad[0] == pytest.approx(
        2 * np.pi * np.sign(road.heading_rad[-1] - road.heading_rad[0]), abs=0.01
    )
