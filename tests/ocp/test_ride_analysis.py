"""Ride analysis: a rider who rides the optimum loses nothing; real runs split their loss."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from descent_env.physics.params import RiderBike
from descent_env.rides.runs import find_runs, map_to_road
from descent_env.road.bundled import DATA_DIR, load_road
from descent_env.road.geodesy import local_to_latlon
from descent_env.road.track import Track
from ocp.min_time import OcpOptions, solve_min_time
from ocp.ride_analysis import ProfileFit, analyse_run, braking, corner_segments


def _ride_of(road, s_m, n_m, t_s, hz: float, noise_m: float, seed: int = 0) -> Track:
    """A GPS ride along a known trajectory (s, n)(t): fixes at ``hz`` with plan noise."""
    t = np.arange(0.0, t_s[-1], 1 / hz)
    xy = road.world(np.interp(t, t_s, s_m), np.interp(t, t_s, n_m))[:, :2]
    xy += np.random.default_rng(seed).normal(0, noise_m, xy.shape)
    lat, lon = local_to_latlon(xy[:, 0], xy[:, 1], *road.origin_deg)
    return Track("synthetic.gpx", lat, lon, np.zeros_like(lat), t, road.origin_deg)


def test_a_rider_on_the_optimum_loses_nothing(envelopes) -> None:
    """The ride is the optimum itself (over the whole road, sampled at 5 Hz with 0.2 m
    noise): its course time is the optimum's, and both parts of the loss vanish."""
    road = load_road("redebus")
    opts = OcpOptions(spacing_m=1.0, v0_mps=8.0)
    sol = solve_min_time(road, RiderBike(), opts, envelope=envelopes["optimal"])
    assert sol.converged
    mapped = map_to_road(road, _ride_of(road, sol.s_m, sol.n_m, sol.t_s, 5.0, 0.2))
    (run,) = find_runs(mapped, 20.0, 200.0)
    true_time = np.interp(200.0, sol.s_m, sol.t_s) - np.interp(20.0, sol.s_m, sol.t_s)
    assert run.time_s == pytest.approx(true_time, abs=0.03)
    fit = ProfileFit(line_wavelength_m=6.0, speed_wavelength_s=2.0)  # 5 Hz, 0.2 m: little smoothing
    env = envelopes["optimal"]
    a = analyse_run(road, RiderBike(), mapped, run, 20.0, 200.0, env, line_tolerance_m=0.3, fit=fit)
    assert a.converged
    summary = a.summary()
    assert abs(summary["loss_s"]) < 0.05
    assert 0 <= summary["line_loss_s"] < 0.05
    assert abs(summary["speed_loss_s"]) < 0.05
    # the estimated line and speed follow the true ones
    truth_n = np.interp(a.rider.s_m, sol.s_m, sol.n_m)
    assert np.sqrt(np.mean((a.rider.n_m - truth_n) ** 2)) < 0.3
    inner = (a.rider.s_m > 25) & (a.rider.s_m < 195)
    truth_v = np.interp(a.rider.s_m, sol.s_m, sol.v_mps)
    assert np.abs(a.rider.v_mps - truth_v)[inner].max() < 1.0  # braking onsets blurred over ~2 s
    # the g-g usage of the rider's path (inverse dynamics of the estimate): the optimum's own,
    # on the edge in the corners, blurred as the speed and line estimates are
    for c in summary["corners"]:
        assert c["optimal_grip_usage_p90"] == pytest.approx(1.0, abs=1e-3)
        assert 0.85 < c["rider_grip_usage_p90"] < 1.2
    truth_use = np.interp(a.gg.s_m, a.free.s_m, a.optimal_grip_usage)
    assert np.median(np.abs(a.gg.usage - truth_use)) < 0.12


def test_braking_points_of_a_known_profile() -> None:
    """A profile at 15 m/s that brakes at 3 m/s² from s = 40 m to 8 m/s, then accelerates."""
    s = np.linspace(0.0, 100.0, 1001)
    d = (15.0**2 - 8.0**2) / (2 * 3.0)  # 26.8 m
    v = np.where(s < 40, 15.0, np.sqrt(np.maximum(15.0**2 - 2 * 3.0 * (s - 40), 8.0**2)))
    v = np.where(s > 40 + d + 5, np.sqrt(8.0**2 + 2 * 1.0 * np.maximum(s - 40 - d - 5, 0)), v)
    (row,) = braking(s, v, [("bend", 0.0, 100.0)])
    assert row["brake_s_m"] == pytest.approx(40.0, abs=0.3)  # 0.05 m/s of plateau: 0.25 m at 3 m/s²
    assert row["min_speed_mps"] == pytest.approx(8.0, abs=1e-6)
    assert row["mean_decel_mps2"] == pytest.approx(3.0, rel=0.02)
    (flat,) = braking(s, np.full_like(s, 10.0), [("straight", 0.0, 100.0)])
    assert flat["brake_s_m"] is None and flat["braking_distance_m"] == 0.0


def test_corner_segments_cover_the_course() -> None:
    road = load_road("redebus")  # two hairpins
    segs = corner_segments(road, 10.0, 210.0)
    assert len(segs) == 2
    assert segs[0][1] == 10.0 and segs[-1][2] == 210.0
    assert all(a[2] == b[1] for a, b in zip(segs, segs[1:], strict=False))


@pytest.mark.slow  # 70-100 s on 2 cores: 22 OCP solves; a rider on the optimum (below) covers the chain
def test_redebus_runs_analysed(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    """The 11 runs: each optimum below the run; free ≤ own line; the split adds up, in
    total and over the segments; the files are written."""
    from descent_env.cli import main

    gpx = str(DATA_DIR / "redebus_repeated_runs.gpx")
    argv = ["ride", "analyse", gpx, "--road", "redebus", "--start-m", "10", "--end-m", "210"]
    assert main([*argv, "--out", str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["runs"]) == 11
    for r in out["runs"]:
        assert r["converged"]
        assert r["optimal_time_s"] < r["time_s"]
        assert r["optimal_time_s"] <= r["fixed_line_optimal_time_s"] + 1e-3
        assert r["loss_s"] == pytest.approx(r["line_loss_s"] + r["speed_loss_s"], abs=2e-3)
        segs = r["segments"]
        assert sum(x["time_s"] for x in segs) == pytest.approx(r["time_s"], abs=0.01)
        assert sum(x["optimal_time_s"] for x in segs) == pytest.approx(r["optimal_time_s"], abs=0.01)
        assert len(r["corners"]) == 2
    fastest = min(out["runs"], key=lambda r: r["time_s"])
    assert 0.02 < fastest["loss_s"] / fastest["optimal_time_s"] < 0.15
    with (tmp_path / "corners.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 22
    assert (tmp_path / "loss_split.png").stat().st_size > 0 and (tmp_path / "run_11.png").exists()
    assert (tmp_path / "run_11_gg.png").stat().st_size > 0
    # 1 Hz fixes up to 14 m off a 5 m road: the grip estimates scatter about the edge
    assert all(0.5 < r["grip_usage_p90"] < 4.0 for r in out["runs"])


def test_ride_without_a_run_is_a_clear_error(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    from descent_env.cli import main
    from descent_env.road.track import write_gpx

    road = load_road("redebus")
    s = np.linspace(road.length_m - 5, 5, 60)  # only ever climbing
    ride = _ride_of(road, s, np.zeros_like(s), np.arange(60.0) * 2, 1.0, 0.5)
    path = write_gpx(ride, tmp_path / "uphill.gpx")
    assert main(["ride", "analyse", str(path), "--road", "redebus"]) == 2
    assert "no downhill pass" in capsys.readouterr().err
