"""Odd and bad road files: each is read right or refused naming the file, the field and
the value. The reference road is a known one: 1 km of a 6 % descent on an arc of R = 300 m,
a fix every 10 m at 10 m/s."""

from __future__ import annotations

import codecs
import random
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from descent_env.errors import RoadDataError
from descent_env.road.files import road_from_file

LENGTH_M, STEP_M, GRADE, RADIUS_M = 1000.0, 10.0, 0.06, 300.0
LAT0, LON0, M_PER_DEG = 45.0, 7.0, 111_195.0


def _points(offset_m: float = 0.0) -> list[list[float]]:
    """lat, lon, ele, time of the reference ride (plan length ``LENGTH_M``)."""
    rows = []
    for k in range(int(LENGTH_M / STEP_M) + 1):
        s = k * STEP_M / np.sqrt(1 + GRADE**2)  # plan distance
        a = s / RADIUS_M
        x, y = RADIUS_M * np.sin(a) + offset_m, RADIUS_M * (1 - np.cos(a))
        lat = LAT0 + y / M_PER_DEG
        lon = LON0 + x / (M_PER_DEG * np.cos(np.radians(LAT0)))
        rows.append([lat, lon, 500.0 - GRADE * s, k * STEP_M / 10.0])
    return rows


def _gpx(rows: list[list], name: str = "ride", encoding: str = "UTF-8", segments: int = 1) -> str:
    pts = []
    for lat, lon, ele, t in rows:
        e = "" if ele is None else f"<ele>{ele}</ele>"
        stamp = f"<time>2026-05-01T10:{int(t) // 60:02d}:{t % 60:06.3f}Z</time>" if t is not None else ""
        pts.append(f'<trkpt lat="{lat:.8f}" lon="{lon:.8f}">{e}{stamp}</trkpt>')
    cut = np.array_split(np.array(pts, dtype=object), segments)
    segs = "".join(f"<trkseg>{''.join(c)}</trkseg>" for c in cut)
    return (
        f'<?xml version="1.0" encoding="{encoding}"?>\n<gpx version="1.1" creator="test" '
        f'xmlns="http://www.topografix.com/GPX/1/1"><trk><name>{name}</name>{segs}</trk></gpx>\n'
    )


def _kml(rows: list[list]) -> str:
    tuples = " ".join(
        f"{lon:.8f},{lat:.8f}" + ("" if ele is None else f",{ele}") for lat, lon, ele, _ in rows
    )
    return (
        '<?xml version="1.0" encoding="UTF-8"?><kml xmlns="http://www.opengis.net/kml/2.2"><Placemark>'
        f"<LineString><coordinates>{tuples}</coordinates></LineString></Placemark></kml>"
    )


def _csv(rows: list[list], header: str = "lat,lon,ele") -> str:
    return header + "\n" + "".join(f"{lat:.8f},{lon:.8f},{ele}\n" for lat, lon, ele, _ in rows)


def _xy_csv(offset_m: float = 0.0, widths: str = "") -> str:
    head = "x_m,y_m,z_m" + widths
    lines = []
    for k in range(int(LENGTH_M / STEP_M) + 1):
        s = k * STEP_M
        a = s / RADIUS_M
        w = {"": "", ",w_tr_right_m": ",2.0", ",w_tr_left_m": ",2.0", ",w_tr_right_m,w_tr_left_m": ",2.0,2.5"}
        x, y = float(RADIUS_M * np.sin(a) + offset_m), float(RADIUS_M * (1 - np.cos(a)))
        lines.append(f"{x!r},{y!r},{-GRADE * s}{w[widths]}")
    return head + "\n" + "\n".join(lines) + "\n"


def _edit(rows: list[list], **at) -> list[list]:
    rows = [list(r) for r in rows]
    for key, value in at.items():
        i, col = key.split("_")[1:]
        rows[int(i)][int(col)] = value
    return rows


def _shuffled_times(rows: list[list]) -> list[list]:
    times = [r[3] for r in rows]
    random.Random(0).shuffle(times)
    return [[*r[:3], t] for r, t in zip(rows, times, strict=True)]


def _jump(rows: list[list], metres: float) -> list[list]:
    dlon = metres / (M_PER_DEG * np.cos(np.radians(LAT0)))
    half = len(rows) // 2
    return rows[:half] + [[lat, lon + dlon, ele, t] for lat, lon, ele, t in rows[half:]]


def _steep(rows: list[list], grade: float) -> list[list]:
    return [[lat, lon, 500.0 - grade * k * STEP_M, t] for k, (lat, lon, _, t) in enumerate(rows)]


REF = _points()
REVERSED_FILE = list(reversed(REF))  # fixes listed backwards, their times right
# name, file content (text, or bytes for encodings), the error's match or None for "read right"
CASES: list[tuple[str, Callable[[], str | bytes], str | None]] = [
    ("plain.gpx", lambda: _gpx(REF), None),
    ("one_fix_no_ele.gpx", lambda: _gpx(_edit(REF, at_40_2=None)), None),
    ("one_fix_nan_ele.gpx", lambda: _gpx(_edit(REF, at_40_2="NaN")), None),
    ("first_fix_no_ele.gpx", lambda: _gpx(_edit(REF, at_0_2=None)), None),
    (
        "long_no_ele.gpx",
        lambda: _gpx([[*r[:2], None if 30 <= k < 70 else r[2], r[3]] for k, r in enumerate(REF)]),
        r"ele: no elevation at points 30\.\.69",
    ),  # fmt: skip
    ("gap_1km.gpx", lambda: _gpx(_jump(REF, 1100.0)), "time: fixes 49 and 50 are 110[0-9] m apart"),
    (
        "gap_65km.gpx",
        lambda: _gpx(_jump(REF, 65_000.0), segments=2),
        "fixes 49 and 50 are 65[0-9]{3} m apart",
    ),
    ("shuffled_times.gpx", lambda: _gpx(_shuffled_times(REF)), "time: fixes .* timestamps out of order"),
    ("reversed_file.gpx", lambda: _gpx(REVERSED_FILE), None),
    (
        "no_times_gap.gpx",
        lambda: _gpx([[*r[:3], None] for r in _jump(REF, 1100.0)]),
        "points: points 49 and 50 are 110[0-9] m apart",
    ),
    ("lat146.gpx", lambda: _gpx(_edit(REF, at_10_0=146.0)), r"trkpt: invalid latitude/longitude \(146"),
    (
        "ele_1e12.gpx",
        lambda: _gpx(_edit(REF, at_20_2=1e12)),
        "points: the elevation jumps by 1e\\+12 m over 10.0 m between points 19 and 20",
    ),
    (
        "grade839.gpx",
        lambda: _gpx(_steep(REF, 8.39)),
        "the elevation jumps by 83.9 m over 10.0 m .* 83[89] %",
    ),
    ("grade60.gpx", lambda: _gpx(_steep(REF, 1.2)), "pitch_rad: a grade of 1[12][0-9] % at s ="),
    ("latin1.gpx", lambda: _gpx(REF, name="Col de l'Iséran", encoding="ISO-8859-1").encode("latin-1"), None),
    ("utf16.gpx", lambda: _gpx(REF, encoding="UTF-16").encode("utf-16"), None),
    ("bom.gpx", lambda: codecs.BOM_UTF8 + _gpx(REF).encode(), None),
    ("binary.gpx", lambda: bytes(range(256)) * 4, "binary.gpx: file: is binary"),
    (
        "bad_utf8.gpx",
        lambda: _gpx(REF, name="x\udcff").encode("utf-8", "surrogateescape"),
        "bad_utf8.gpx: encoding: not valid UTF-8 at byte",
    ),  # fmt: skip
    (
        "mixed_2d_3d.kml",
        lambda: _kml([[*r[:2], None if k % 3 == 0 else r[2], r[3]] for k, r in enumerate(REF)]),
        None,
    ),  # fmt: skip
    (
        "lat146.csv",
        lambda: _csv(_edit(REF, at_5_0=146.0)),
        r"lat146.csv: lat/lon: invalid latitude/longitude \(146",
    ),
    ("bom.csv", lambda: codecs.BOM_UTF8 + _csv(REF).encode(), None),
    ("utf16.csv", lambda: _csv(REF).encode("utf-16"), None),
    (
        "no_left_width.csv",
        lambda: _xy_csv(widths=",w_tr_right_m"),
        "w_tr_left_m: column missing while w_tr_right_m",
    ),
    (
        "no_right_width.csv",
        lambda: _xy_csv(widths=",w_tr_left_m"),
        "w_tr_right_m: column missing while w_tr_left_m",
    ),
    (
        "offset_1e15.csv",
        lambda: _xy_csv(offset_m=1e15),
        "points: coordinate x = 1e\\+15 m at point 0 is beyond",
    ),
    ("grade16846.csv", lambda: _csv(_steep(REF, 168.46)), "elevation jumps by 1684.6 m over 10.0 m"),
]


def _write(tmp_path: Path, name: str, make: Callable[[], str | bytes]) -> Path:
    data = make()
    path = tmp_path / name
    path.write_bytes(data if isinstance(data, bytes) else data.encode("utf-8"))
    return path


@pytest.mark.parametrize(("name", "make", "match"), CASES, ids=[c[0] for c in CASES])
def test_road_file(tmp_path: Path, name: str, make: Callable[[], str | bytes], match: str | None) -> None:
    path = _write(tmp_path, name, make)
    if match is not None:
        with pytest.raises(RoadDataError, match=match) as e:
            road_from_file(path)
        assert name in str(e.value)
        return
    road = road_from_file(path)  # read right: the reference's length, grade and radius
    assert road.length_m == pytest.approx(LENGTH_M, rel=0.02)
    assert road.mean_grade == pytest.approx(GRADE, abs=0.005)
    assert road.max_grade < 2 * GRADE
    inner = (road.s_m > 50) & (road.s_m < road.length_m - 50)  # (points 10 m apart leave the ends loose)
    assert 1 / np.abs(road.omega_z[inner]).max() == pytest.approx(RADIUS_M, rel=0.05)


def test_a_folder_is_not_a_file(tmp_path: Path) -> None:
    (tmp_path / "road.gpx").mkdir()
    with pytest.raises(RoadDataError, match="road.gpx: file: is a folder"):
        road_from_file(tmp_path / "road.gpx")


def test_widths_given_on_both_sides_are_kept(tmp_path: Path) -> None:
    road = road_from_file(_write(tmp_path, "w.csv", lambda: _xy_csv(widths=",w_tr_right_m,w_tr_left_m")))
    assert np.allclose(road.width_right_m, 2.0, atol=0.01) and np.allclose(road.width_left_m, 2.5, atol=0.01)


def test_a_projected_offset_leaves_the_geometry_as_it_is(tmp_path: Path) -> None:
    # UTM-sized coordinates (5,000 km) give the same road as the same points near 0
    near = road_from_file(_write(tmp_path, "near.csv", lambda: _xy_csv()))
    far = road_from_file(_write(tmp_path, "far.csv", lambda: _xy_csv(offset_m=5e6)))
    assert far.min_radius_m == pytest.approx(near.min_radius_m, rel=1e-3)
    assert far.length_m == pytest.approx(near.length_m, rel=1e-6)


def test_count() -> None:
    assert len(CASES) >= 25  # the table the hardening issue's note reports
