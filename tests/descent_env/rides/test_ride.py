"""Rides on roads: runs found and timed at the gates, on real and synthetic rides."""

from __future__ import annotations

import numpy as np
import pytest

from descent_env.errors import RoadDataError
from descent_env.rides.runs import find_runs, map_to_road
from descent_env.road.bundled import DATA_DIR, load_road
from descent_env.road.geodesy import local_to_latlon
from descent_env.road.synthetic import l218_like
from descent_env.road.track import Track, read_gpx


def test_redebus_repeated_runs() -> None:
    road = load_road("redebus")
    runs = find_runs(map_to_road(road, read_gpx(DATA_DIR / "redebus_repeated_runs.gpx")), 10.0, 210.0)
    assert len(runs) == 11  # the rider's 11 downhill passes (SOURCES.md)
    times = np.array([r.time_s for r in runs])
    assert (times > 16.5).all() and (times < 19.5).all()
    assert all(b.t_start_s > a.t_end_s for a, b in zip(runs, runs[1:], strict=False))


def test_sa_calobra_out_of_order_ride_is_one_descent() -> None:
    road = load_road("sa-calobra")
    ride = read_gpx(DATA_DIR / "sa_calobra_ride.gpx")  # out of time order in the file
    runs = find_runs(map_to_road(road, ride), 10.0, road.length_m - 10.0)
    assert len(runs) == 1
    assert runs[0].time_s == pytest.approx(961, abs=15)  # ~16 min


def test_synthetic_ride_is_timed_back_within_the_sampling_error() -> None:
    road = load_road("redebus")
    rng = np.random.default_rng(4)
    # down at 11 m/s, back up at 3 m/s, twice; 1 Hz fixes with 2 m GPS noise
    down = np.arange(0.0, road.length_m, 11.0)
    up = np.arange(road.length_m, 0.0, -3.0)
    s = np.concatenate([down, up, down, up])
    t = np.arange(len(s), dtype=float)
    xy = road.world(s)[:, :2] + rng.normal(0, 2.0, (len(s), 2))
    lat, lon = local_to_latlon(xy[:, 0], xy[:, 1], *road.origin_deg)
    ride = Track("synthetic", lat, lon, np.zeros_like(lat), t, road.origin_deg)
    runs = find_runs(map_to_road(road, ride), 10.0, 210.0)
    assert len(runs) == 2
    for run in runs:
        assert run.time_s == pytest.approx(200.0 / 11.0, abs=0.35)  # 2 m noise at 11 m/s


@pytest.mark.parametrize("stamp", ["exact", "whole seconds"])
def test_gate_speeds_of_a_steady_ride_are_its_speed(stamp: str) -> None:
    """Down redebus at a steady 11 m/s, a fix every 0.5 s, stamped exactly or (as the
    bundled Redebus file) with the whole second: both gates give 11 m/s (the ride going on
    a second past each, as the estimate reads the fixes a stamp either side). Whole-second stamps
    put two fixes on one stamp (Δs/Δt over the fixes either side was inf at the finish of 4
    of the file's 11 runs) or 1.5 intervals in one second (+50 %)."""
    from descent_env.rides.runs import gate_speed

    road = load_road("redebus")
    s = np.arange(0.0, road.length_m, 5.5)
    t = 0.5 * np.arange(len(s))
    lat, lon = local_to_latlon(*road.world(s)[:, :2].T, *road.origin_deg)
    stamps = t if stamp == "exact" else np.floor(t)
    mapped = map_to_road(road, Track("steady", lat, lon, np.zeros_like(lat), stamps, road.origin_deg))
    (run,) = find_runs(mapped, 10.0, 200.0)
    for gate in (10.0, 200.0):
        assert gate_speed(mapped, run, gate) == pytest.approx(11.0, rel=1e-6)
    with pytest.raises(ValueError, match="does not pass gate_m"):
        gate_speed(mapped, run, 215.0)


def test_bad_rides() -> None:
    road = load_road("redebus")
    ride = read_gpx(DATA_DIR / "redebus_repeated_runs.gpx")
    untimed = Track(
        ride.source, ride.lat_deg, ride.lon_deg, ride.ele_m, np.full(ride.n_points, np.nan), ride.origin_deg
    )
    with pytest.raises(RoadDataError, match="no timestamps"):
        map_to_road(road, untimed)
    with pytest.raises(RoadDataError, match="no fix lies within"):
        map_to_road(load_road("arcalis"), ride)  # a road elsewhere
    with pytest.raises(RoadDataError, match="no geographic origin"):
        map_to_road(l218_like(), ride)


def test_ride_runs_cli(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from descent_env.cli import main

    gpx = str(DATA_DIR / "redebus_repeated_runs.gpx")
    assert (
        main(["ride", "runs", gpx, "--road", "redebus", "--start-m", "10", "--end-m", "210", "--json"]) == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert len(out["runs"]) == 11
    assert main(["ride", "runs", gpx, "--road", "arcalis"]) == 2
    assert "no fix lies within" in capsys.readouterr().err


_FIT_CRC = [0x0000, 0xCC01, 0xD801, 0x1400, 0xF001, 0x3C00, 0x2800, 0xE401,
            0xA001, 0x6C00, 0x7800, 0xB401, 0x5000, 0x9C01, 0x8801, 0x4400]  # fmt: skip


def _fit_crc(data: bytes) -> int:
    """The FIT SDK's CRC-16 (two nibbles a byte)."""
    crc = 0
    for byte in data:
        for nibble in (byte & 0xF, byte >> 4):
            tmp = _FIT_CRC[crc & 0xF]
            crc = ((crc >> 4) & 0x0FFF) ^ tmp ^ _FIT_CRC[nibble]
    return crc


def _write_fit(track: Track, path, unix_start: float = 1_630_000_000.0) -> None:
    """A minimal FIT activity, encoded by hand from the FIT protocol: file_id, then one
    record (timestamp, position in semicircles, altitude) per point."""
    import struct

    fit_epoch = 631_065_600  # 1989-12-31T00:00:00Z in Unix seconds
    body = bytearray()
    body += bytes([0x40, 0, 0]) + struct.pack("<HB", 0, 1) + bytes([0, 1, 0x00])  # define file_id
    body += bytes([0x00, 4])  # file_id.type = activity
    fields = [(253, 4, 0x86), (0, 4, 0x85), (1, 4, 0x85), (2, 2, 0x84)]
    body += bytes([0x41, 0, 0]) + struct.pack("<HB", 20, len(fields))  # define record (local 1)
    body += b"".join(bytes(f) for f in fields)
    for lat, lon, ele, t in zip(track.lat_deg, track.lon_deg, track.ele_m, track.time_s, strict=True):
        body += bytes([0x01]) + struct.pack(
            "<IiiH", int(unix_start + t - fit_epoch), round(lat / 180 * 2**31), round(lon / 180 * 2**31),
            round((ele + 500) * 5),
        )  # fmt: skip
    header = struct.pack("<BBHI4s", 14, 0x20, 2132, len(body), b".FIT")
    header += struct.pack("<H", _fit_crc(header))
    path.write_bytes(header + bytes(body) + struct.pack("<H", _fit_crc(header + bytes(body))))


def test_a_fit_file_gives_the_runs_of_the_same_ride_in_gpx(tmp_path) -> None:
    from descent_env.road.track import read_fit

    gpx = read_gpx(DATA_DIR / "redebus_repeated_runs.gpx")
    _write_fit(gpx, tmp_path / "ride.fit")
    fit = read_fit(tmp_path / "ride.fit")
    np.testing.assert_allclose(fit.lat_deg, gpx.lat_deg, atol=1e-7)  # semicircles: ~1 cm
    np.testing.assert_allclose(fit.time_s, gpx.time_s)
    road = load_road("redebus")
    a = find_runs(map_to_road(road, gpx), 10.0, 210.0)
    b = find_runs(map_to_road(road, fit), 10.0, 210.0)
    assert [r.time_s for r in b] == pytest.approx([r.time_s for r in a], abs=1e-3)
    broken = tmp_path / "broken.fit"
    broken.write_bytes((tmp_path / "ride.fit").read_bytes()[:-7] + b"\x00" * 7)
    with pytest.raises(RoadDataError, match="not a valid FIT file"):
        read_fit(broken)


def test_a_ride_through_a_knot_stays_on_its_branch() -> None:
    """A road passing over itself (its branches cross in plan at right angles): a rider's
    fix 2 m past the crossing, off by 2.5 m along the other branch, is nearer that branch in
    plan. The ride's times keep it on the rider's own (within reach of the last fix)."""
    from descent_env.rides.runs import plan_to_road
    from descent_env.road.synthetic import arc, build_road, straight

    road = build_road([straight(150.0), arc(1.5 * np.pi * 20.0, 20.0), straight(150.0)], name="knot",
                      grade_profile=((0.0, 0.02),), width_left_m=2.0, width_right_m=2.0)  # fmt: skip
    s_true = np.arange(0.0, road.length_m - 1.0, 8.0)  # about 8 m/s, a fix a second
    i = int(np.argmin(np.abs(s_true - 266.2)))
    s_true[i] = 266.2  # 2 m past the exit's crossing over the entry (s = 130 m)
    xy = road.world(s_true, 0.0)[:, :2]
    heading = road.interp(130.0, "heading_rad")
    xy[i] += 2.5 * np.array([np.cos(heading), np.sin(heading)])  # the fix's error: along the entry
    s_plain = plan_to_road(road, xy)[0]
    assert abs(s_plain[i] - s_true[i]) > 100  # the nearest point in plan: the other branch
    s, n, d = plan_to_road(road, xy, np.arange(len(s_true), dtype=float))
    assert abs(s[i] - s_true[i]) < 3.0
    np.testing.assert_allclose(np.delete(s, i), np.delete(s_true, i), atol=0.05)


def test_a_fix_nearer_the_other_leg_of_a_hairpin_stays_on_its_own() -> None:
    """A 180° hairpin of 6 m radius (its legs 12 m apart): a fix 5 m before the bend, off
    by 7 m towards the exit leg, is nearer that leg (5 m) in plan, and the exit leg is within
    a second's reach (39 m along the road). Matched as a chain, the step there and back costs
    more than the fix's 2 m: it stays on the entry leg; also when the next fix shares its
    whole-second stamp (0 s apart, 16 m on)."""
    from descent_env.rides.runs import plan_to_road
    from descent_env.road.synthetic import arc, build_road, straight

    road = build_road([straight(100.0), arc(np.pi * 6.0, 6.0), straight(100.0)], name="hairpin",
                      grade_profile=((0.0, 0.02),), width_left_m=2.0, width_right_m=2.0)  # fmt: skip
    s_true = np.arange(5.0, road.length_m - 1.0, 10.0)  # 10 m/s, a fix a second
    i = int(np.argmin(np.abs(s_true - 95.0)))
    xy = road.world(s_true, 0.0)[:, :2]
    xy[i] = road.world(np.array([s_true[i]]), 7.0)[0, :2]  # 7 m to the left: towards the exit leg
    s_plain = plan_to_road(road, xy)[0]
    assert abs(s_plain[i] - s_true[i]) > 20  # the nearest point in plan: the exit leg
    s, n, d = plan_to_road(road, xy, np.arange(len(s_true), dtype=float))
    assert abs(s[i] - s_true[i]) < 0.5 and abs(n[i] - 7.0) < 0.5
    np.testing.assert_allclose(np.delete(s, i), np.delete(s_true, i), atol=0.05)
    # the next fix on the same whole-second stamp, 16 m on: 0 s between them is up to a second
    t = np.arange(len(s_true), dtype=float)
    t[i + 1 :] -= 1.0
    s_true[i + 1] += 6.0
    xy[i + 1] = road.world(s_true[i + 1 : i + 2], 0.0)[0, :2]
    s = plan_to_road(road, xy, t)[0]
    np.testing.assert_allclose(np.delete(s, i), np.delete(s_true, i), atol=0.05)
    assert abs(s[i] - s_true[i]) < 0.5


def test_the_sa_calobra_ride_has_no_jumps_between_branches() -> None:
    """The bundled ride through Sa Calobra's knot: consecutive fixes advance along the road
    by about their distance in plan (the nearest point alone put three of them 140 m away)."""
    road = load_road("sa-calobra")
    mapped = map_to_road(road, read_gpx(DATA_DIR / "sa_calobra_ride.gpx"))
    on = np.isfinite(mapped.s_m)
    ds = np.abs(np.diff(mapped.s_m[on]))
    chord = np.linalg.norm(np.diff(mapped.xy_m[on], axis=0), axis=1)
    assert (ds <= 3 * chord + 5).all(), np.flatnonzero(ds > 3 * chord + 5)


def test_a_ride_round_a_loop_crosses_its_seam() -> None:
    """Two laps of a closed 50 m circle: at the seam s goes from L back to 0, which is one
    step along the loop, not a jump (the fixes stay where they are)."""
    from descent_env.rides.runs import plan_to_road
    from descent_env.road.fit import fit_ribbon

    angle = np.linspace(0.0, 2 * np.pi, 721)[:-1]
    loop = fit_ribbon(np.column_stack([50 * np.cos(angle), 50 * np.sin(angle), np.zeros_like(angle)]),
                      name="loop", source="test", closed=True)  # fmt: skip
    s_true = np.arange(3.0, 2 * loop.length_m, 9.0)  # 9 m/s, a fix a second
    xy = loop.world(s_true % loop.length_m, 0.0)[:, :2]
    s, n, d = plan_to_road(loop, xy, np.arange(len(xy), dtype=float))
    assert d.max() < 0.05
    wrapped = (s - s_true + loop.length_m / 2) % loop.length_m - loop.length_m / 2
    assert np.abs(wrapped).max() < 0.05
    # fixes with 4 m of noise: one branch within reach, so each fix's nearest point (the
    # seam's vertex, the loop's last and first, is no candidate of its own)
    rng = np.random.default_rng(3)
    s_true = np.arange(0.0, 50 * loop.length_m, 9.0)
    xy = loop.world(s_true % loop.length_m, 0.0)[:, :2] + rng.normal(0.0, 4.0, (len(s_true), 2))
    s, n, d = plan_to_road(loop, xy, np.arange(len(xy), dtype=float))
    s_plain, n_plain, d_plain = plan_to_road(loop, xy)
    np.testing.assert_allclose(d, d_plain, atol=1e-9)
    np.testing.assert_allclose(n, n_plain, atol=1e-6)
