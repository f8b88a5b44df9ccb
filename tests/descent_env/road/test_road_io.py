"""Bad input: each gives a RoadDataError that names the file and the problem."""

from __future__ import annotations

from pathlib import Path

import pytest

from descent_env.errors import RoadDataError
from descent_env.road.bundled import load_road
from descent_env.road.files import road_from_file
from descent_env.road.track import read_gpx


def _write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("name", "text", "match"),
    [
        ("empty.csv", "", "empty.csv: file: is empty"),
        ("header_only.csv", "x_m,y_m\n", "no data rows"),
        ("single.csv", "x_m,y_m\n1,2\n", "1 point"),
        ("nan.csv", "x_m,y_m\n0,0\n1,nan\n2,0\n", "y_m: non-finite value nan at line 3"),
        ("dup.csv", "x_m,y_m\n0,0\n1,0\n1,0\n2,0\n", "duplicate consecutive points 1 and 2"),
        (
            "neg.csv",
            "x_m,y_m,w_tr_right_m,w_tr_left_m\n0,0,1,1\n1,0,-1,1\n2,0,1,1\n",
            "w_tr_right_m|width_right_m",
        ),
        ("text.csv", "x_m,y_m\n0,0\n1,abc\n", "y_m: non-numeric value 'abc' at line 3"),
        ("noheader.csv", "0,0\n1,1\n", "header: missing"),
        ("ragged.csv", "x_m,y_m\n0,0\n1\n", "line 3: 1 values for 2 columns"),
        ("unknown.csv", "a,b\n0,0\n1,1\n", "no known columns"),
        ("bounds.csv", "right_bound_x,right_bound_y\n0,0\n1,1\n", "right_bound_z"),
    ],
)
def test_bad_csv(tmp_path: Path, name: str, text: str, match: str) -> None:
    path = _write(tmp_path, name, text)
    with pytest.raises(RoadDataError, match=match) as e:
        road_from_file(path)
    assert name in str(e.value)


def test_gpx_without_track(tmp_path: Path) -> None:
    path = _write(
        tmp_path,
        "empty.gpx",
        '<?xml version="1.0"?><gpx version="1.1" creator="t" xmlns="http://www.topografix.com/GPX/1/1">'
        "<metadata><name>x</name></metadata></gpx>",
    )
    with pytest.raises(RoadDataError, match="empty.gpx: trk: no track or route points"):
        read_gpx(path)


def test_gpx_not_xml(tmp_path: Path) -> None:
    with pytest.raises(RoadDataError, match="bad.gpx: gpx: not a valid GPX"):
        read_gpx(_write(tmp_path, "bad.gpx", "this is not xml"))


def test_kml_without_linestring(tmp_path: Path) -> None:
    path = _write(tmp_path, "p.kml", '<kml xmlns="http://www.opengis.net/kml/2.2"><Placemark/></kml>')
    with pytest.raises(RoadDataError, match="p.kml: LineString"):
        road_from_file(path)


def test_gpx_route_and_times(tmp_path: Path) -> None:
    pts = "".join(f'<rtept lat="{46 + i * 1e-4}" lon="11.0"><ele>{1000 - i}</ele></rtept>' for i in range(20))
    path = _write(
        tmp_path,
        "route.gpx",
        f'<gpx version="1.1" creator="t" xmlns="http://www.topografix.com/GPX/1/1"><rte>{pts}</rte></gpx>',
    )
    track = read_gpx(path)
    assert track.n_points == 20 and not track.has_time
    road = road_from_file(path)
    assert road.drop_m == pytest.approx(19.0, abs=0.1)
    assert road.length_m == pytest.approx(19 * 11.13, rel=0.01)
    assert road.width_m[0] == pytest.approx(3.0)  # the default lane


def test_unknown_road_name_and_missing_file() -> None:
    with pytest.raises(RoadDataError, match="neither a bundled road"):
        load_road("no-such-road")
    with pytest.raises(RoadDataError, match="file: not found"):
        load_road("/no/such/file.csv")
