"""The minimum-time OCP against known optima and independent checks."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from descent_env.physics import dynamics as dyn
from descent_env.physics.loads import Loads
from descent_env.physics.params import GRAVITY_MPS2, RiderBike
from descent_env.road.synthetic import arc, build_road, l218_like, straight
from ocp.min_time import OcpOptions, solve_min_time


@pytest.fixture(scope="module")
def l218_solution(envelopes):
    road = l218_like()
    sol = solve_min_time(road, RiderBike(), OcpOptions(nodes=1000), envelope=envelopes["optimal"])
    return road, sol


def test_straight_grade_without_power_is_the_coasting_ode(envelopes) -> None:
    grade, length, v0 = 0.08, 600.0, 5.0
    rider = RiderBike(max_power_w=0.0)
    road = build_road(
        [straight(length)], name="ramp", grade_profile=[(0, grade)], width_left_m=2, width_right_m=2
    )
    sol = solve_min_time(road, rider, OcpOptions(spacing_m=2.0, v0_mps=v0), envelope=envelopes["optimal"])
    assert sol.converged, sol.status
    # independent: v dv/ds = g sin ϑ − F_d/m, t = ∫ ds / v
    k = 0.5 * rider.air_density_kgpm3 * rider.cda_m2 / rider.mass_kg
    g_sin = GRAVITY_MPS2 * np.sin(np.arctan(grade))
    ode = solve_ivp(
        lambda s, y: [(g_sin - k * y[0] ** 2) / y[0], 1 / y[0]],
        (0, length),
        [v0, 0.0],
        rtol=1e-11,
        atol=1e-11,
    )
    assert sol.time_s == pytest.approx(ode.y[1, -1], rel=1e-3)
    assert sol.v_mps[-1] == pytest.approx(ode.y[0, -1], rel=1e-3)
    np.testing.assert_allclose(sol.n_m, 0.0, atol=1e-3)  # no reason to leave the straight line


def test_circle_at_the_cornering_limit_on_the_inside_edge(envelopes) -> None:
    radius, width = 40.0, 3.0
    rider = RiderBike(max_power_w=5000.0)
    road = build_road([arc(300.0, radius)], name="ring", width_left_m=width, width_right_m=width)
    sol = solve_min_time(road, rider, OcpOptions(spacing_m=1.0, v0_mps=15.0), envelope=envelopes["optimal"])
    assert sol.converged, sol.status
    mid = (sol.s_m > 120) & (sol.s_m < 220)
    np.testing.assert_allclose(sol.n_m[mid], width, atol=0.02)  # on the inside (left) edge
    # independent: steady speed on radius R − w where (a_x = 0, a_y = v²/(R − w)) is on the edge
    env = envelopes["optimal"].with_rider(rider)
    r_in = radius - width

    def edge(v: float) -> float:
        ax_needed = 0.0  # steady: the tyres hold the speed against drag
        return float(env.usage(ax_needed, v**2 / r_in, Loads(v_mps=v))) - 1.0

    v_limit = brentq(edge, 5.0, 30.0)
    np.testing.assert_allclose(sol.v_mps[mid], v_limit, rtol=5e-3)
    assert sol.usage[mid].min() > 0.995


def test_mirrored_segment_gives_the_same_time_and_a_mirrored_line(envelopes) -> None:
    road = l218_like()
    opts = OcpOptions(s_start_m=1380.0, s_end_m=1600.0, spacing_m=1.0, v0_mps=18.0)
    a = solve_min_time(road, RiderBike(), opts, envelope=envelopes["optimal"])
    b = solve_min_time(road.mirrored(), RiderBike(), opts, envelope=envelopes["optimal"])
    assert a.converged and b.converged
    assert b.time_s == pytest.approx(a.time_s, rel=1e-5)
    np.testing.assert_allclose(b.n_m, -a.n_m, atol=2e-3)


def test_wider_road_and_more_grip_are_never_slower(envelopes) -> None:
    road = l218_like()
    opts = OcpOptions(s_start_m=1380.0, s_end_m=1600.0, spacing_m=1.0, v0_mps=18.0)
    env = envelopes["optimal"]
    base = solve_min_time(road, RiderBike(), opts, envelope=env)
    wider = replace(road, width_left_m=road.width_left_m + 0.5, width_right_m=road.width_right_m + 0.5)
    assert solve_min_time(wider, RiderBike(), opts, envelope=env).time_s < base.time_s
    assert solve_min_time(road, RiderBike(mu=0.85), opts, envelope=env).time_s < base.time_s
    # and margins cost time
    safe = solve_min_time(
        road, RiderBike(), replace(opts, gg_margin_mps2=1.2, lateral_margin_m=0.5), envelope=env
    )
    assert safe.time_s > base.time_s


def test_l218_solution_passes_independent_checks(l218_solution, envelopes) -> None:
    road, sol = l218_solution
    assert sol.converged, sol.status
    # the exact envelope at every node, through the numpy query (the OCP used a rounded,
    # never larger one)
    loads = Loads.at(road, sol.s_m, sol.n_m, sol.chi_rad, sol.v_mps)
    exact = envelopes["optimal"].usage(sol.ax_mps2, sol.ay_mps2, loads)
    assert exact.max() <= 1 + 1e-6
    assert (exact <= sol.usage + 1e-9).all()
    # the width
    assert (sol.n_m <= road.interp(sol.s_m, "width_left_m") + 1e-6).all()
    assert (sol.n_m >= -road.interp(sol.s_m, "width_right_m") - 1e-6).all()

    # the dynamics: integrate the controls (linear in s) with an adaptive ODE solver
    def rhs(s, y):
        n, chi, v, _ = y
        ax, ay = np.interp(s, sol.s_m, sol.ax_mps2), np.interp(s, sol.s_m, sol.ay_mps2)
        ox, oz = road.interp(s, "omega_x"), road.interp(s, "omega_z")
        return list(dyn.state_derivatives(n, chi, v, ax, ay, ox, oz))

    y0 = [sol.n_m[0], sol.chi_rad[0], sol.v_mps[0], 0.0]
    ode = solve_ivp(rhs, (sol.s_m[0], sol.s_m[-1]), y0, rtol=1e-9, atol=1e-9, max_step=1.0)
    assert ode.y[3, -1] == pytest.approx(sol.time_s, rel=5e-3)
    # plausible against the thesis's 106-107 s on the real L218 (see docs/OCP.md)
    assert 90 < sol.time_s < 125


def test_non_convergence_is_reported(envelopes) -> None:
    road = l218_like()
    sol = solve_min_time(road, RiderBike(), OcpOptions(nodes=400, max_iter=3), envelope=envelopes["optimal"])
    assert not sol.converged
    assert "Maximum_Iterations" in sol.status
    assert sol.summary()["converged"] is False


@pytest.mark.parametrize(
    ("options", "match"),
    [
        (dict(lateral_margin_m=3.5), "narrower than the lateral margins"),
        (dict(spacing_m=15.0), "too coarse for the smallest radius"),
        (dict(s_start_m=100.0, s_end_m=5000.0), "leaves the road"),
        (dict(s_start_m=1700.0, s_end_m=1600.0), "must be below s_end_m"),
        (dict(n0_m=5.0), "n0_m"),
        (dict(gg_margin_mps2=8.0), "leaves nothing of the envelope"),
    ],
)
def test_bad_input_before_ipopt(envelopes, options: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        solve_min_time(l218_like(), RiderBike(), OcpOptions(**options), envelope=envelopes["optimal"])


@pytest.mark.parametrize(
    ("options", "match"),
    [
        (dict(v0_mps=0.0), "v0_mps: must be at least v_min_mps = 1 m/s"),
        (dict(v0_mps=float("nan")), "v0_mps: must be a finite number"),
        (dict(spacing_m=float("inf")), "spacing_m: must be a finite number"),
        (dict(spacing_m=1e6), "spacing_m: must lie in"),
        (dict(spacing_m=1e-9), "spacing_m: must lie in"),
        (dict(nodes=100_000_000), "nodes: must lie in"),
        (dict(nodes=2.5), "nodes: must be an integer"),
        (dict(gg_margin_mps2=-1.0), "gg_margin_mps2: must lie in"),
        (dict(gg_margin_mps2=50.0), "gg_margin_mps2: must lie in"),
        (dict(tol=0.0), "tol: must lie in"),
        (dict(v_min_mps=5.0, v_max_mps=2.0), "v_max_mps: must lie in"),
    ],
)
def test_options_are_checked_where_they_enter(options: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        OcpOptions(**options)


def test_a_slower_start_is_never_faster(envelopes) -> None:
    # from rest the discretisation must not let the speed jump (0.1 -> 40 m/s in 2 m gave a
    # faster "optimum" from 0.1 m/s than from 10 m/s): the time is monotone in v0
    road = l218_like()
    times = [
        solve_min_time(road, RiderBike(), OcpOptions(s_end_m=300.0, v0_mps=v0), envelope=envelopes["optimal"])
        for v0 in (1.0, 2.0, 10.0)
    ]
    assert all(sol.converged for sol in times)
    assert times[0].time_s > times[1].time_s > times[2].time_s
    # the first metres from 1 m/s: v² grows by at most 2 a Δs with a below gravity plus traction
    first = times[0]
    gain = np.diff(first.v_mps[:5] ** 2) / (2 * np.diff(first.s_m[:5]))
    assert gain.max() < 1.2 * GRAVITY_MPS2


def test_a_result_outside_the_envelope_is_not_an_optimum(l218_solution, envelopes) -> None:
    from ocp.solution import Solution

    road, sol = l218_solution
    ax = sol.ax_mps2.copy()
    ax[100] = -15.0  # braking beyond what the tyres give (about 1 g on the level)
    bad = Solution.from_states(
        road, sol.rider, envelopes["optimal"], sol.s_m, sol.n_m, sol.chi_rad, sol.v_mps, ax, sol.ay_mps2,
        0.0, "Solve_Succeeded", True, sol.iterations, sol.solve_wall_s,
    )  # fmt: skip
    assert not bad.converged
    assert f"at s = {sol.s_m[100]:.1f} m" in bad.status
    assert sol.converged and sol.usage.max() <= 1.001


def test_save_load_and_csv(l218_solution, tmp_path) -> None:
    from ocp.solution import Solution

    _, sol = l218_solution
    path = sol.save(tmp_path / "sol.npz")
    back = Solution.load(path)
    np.testing.assert_array_equal(back.v_mps, sol.v_mps)
    assert back.summary() == sol.summary()
    assert (tmp_path / "sol.json").is_file()
    csv = sol.to_csv(tmp_path / "sol.csv")
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert table.shape == (sol.nodes, 11)
    assert table[-1, 1] == pytest.approx(sol.time_s, abs=1e-5)


def test_fixed_line_mode(envelopes) -> None:
    road = l218_like()
    env = envelopes["optimal"]
    opts = OcpOptions(s_start_m=1380.0, s_end_m=1600.0, spacing_m=1.0, v0_mps=18.0)
    free = solve_min_time(road, RiderBike(), opts, envelope=env)
    # the optimal line, fixed: the same optimum (the speed was already optimal on it)
    same = solve_min_time(road, RiderBike(), replace(opts, fixed_line=(free.s_m, free.n_m)), envelope=env)
    assert same.converged
    np.testing.assert_allclose(same.n_m, free.n_m, atol=1e-9)
    assert same.time_s == pytest.approx(free.time_s, rel=1e-4)
    # the centerline, fixed: slower than the free line; its QSS estimate no faster than its optimum
    centre = solve_min_time(
        road, RiderBike(), replace(opts, fixed_line=(free.s_m, 0 * free.s_m)), envelope=env
    )
    assert centre.converged
    np.testing.assert_allclose(centre.n_m, 0.0, atol=1e-12)
    assert centre.time_s > free.time_s * 1.01
    assert centre.extra["qss_time_s"] >= centre.time_s * (1 - 1e-3)


def test_infeasible_fixed_line_is_refused(envelopes) -> None:
    road = l218_like()
    s = np.linspace(0, road.length_m, 50)
    with pytest.raises(ValueError, match="leaves the usable road at s"):
        solve_min_time(
            road,
            RiderBike(),
            OcpOptions(nodes=500, fixed_line=(s, np.full(50, 4.0))),
            envelope=envelopes["optimal"],
        )


def test_mesh_refinement_adds_nodes_where_the_solution_changes_fast(envelopes) -> None:
    from ocp.min_time import solve_refined

    opts = OcpOptions(s_start_m=1380.0, s_end_m=1600.0, spacing_m=2.0, v0_mps=18.0)
    sols = solve_refined(l218_like(), RiderBike(), opts, envelope=envelopes["optimal"], rounds=2)
    assert len(sols) >= 2 and all(s.converged for s in sols)
    assert sols[-1].nodes > sols[0].nodes
    # nodes went where v changes fast; the refined optimum barely moves (the grid was fine)
    assert sols[-1].accuracy()["max_dv_mps"] < sols[0].accuracy()["max_dv_mps"]
    assert sols[-1].accuracy()["min_spacing_m"] < 2.0
    assert sols[-1].time_s == pytest.approx(sols[0].time_s, rel=2e-4)
    assert sols[1].iterations < sols[0].iterations  # warm start


def test_multi_start_agrees(envelopes) -> None:
    from ocp.min_time import multi_start

    opts = OcpOptions(s_start_m=1380.0, s_end_m=1600.0, spacing_m=2.0, v0_mps=18.0)
    report = multi_start(l218_like(), RiderBike(), opts, envelope=envelopes["optimal"])
    assert len(report["times_s"]) == 4 and all(report["converged"].values())
    assert report["agree"] and report["relative_spread"] < 1e-4


def test_corner_metrics_and_fixed_final_state(l218_solution, envelopes) -> None:
    _, sol = l218_solution
    hairpin = [c for c in sol.extra["corners"] if c["s_start_m"] < 1480 < c["s_end_m"]]
    assert len(hairpin) == 1 and hairpin[0]["side"] == "right"
    c = hairpin[0]
    assert c["min_speed_mps"] == pytest.approx(
        sol.v_mps[(sol.s_m >= c["s_start_m"]) & (sol.s_m <= c["s_end_m"])].min()
    )
    assert c["exit_speed_mps"] > c["min_speed_mps"]
    # a fixed final state is met, and costs time against the free one
    opts = OcpOptions(s_start_m=1380.0, s_end_m=1600.0, spacing_m=1.0, v0_mps=18.0)
    free = solve_min_time(l218_like(), RiderBike(), opts, envelope=envelopes["optimal"])
    fixed = solve_min_time(
        l218_like(), RiderBike(), replace(opts, v_end_mps=10.0, n_end_m=0.0), envelope=envelopes["optimal"]
    )
    assert fixed.converged
    assert fixed.v_mps[-1] == pytest.approx(10.0) and fixed.n_m[-1] == pytest.approx(0.0, abs=1e-9)
    assert fixed.time_s > free.time_s


def test_redebus_optimum_beats_every_recorded_run(envelopes) -> None:
    """Each run's optimum over the 200 m course, entering at the rider's measured speed
    through the start gate: below the run's time, and below the fastest (17.0 s) by a
    plausible margin (the thesis: 7 % below the fastest professional)."""
    from descent_env.rides.runs import find_runs, gate_speed, map_to_road
    from descent_env.road.bundled import DATA_DIR, load_road
    from descent_env.road.track import read_gpx

    road = load_road("redebus")
    mapped = map_to_road(road, read_gpx(DATA_DIR / "redebus_repeated_runs.gpx"))
    runs = find_runs(mapped, 10.0, 210.0)
    gaps = []
    for run in runs:
        v0 = gate_speed(mapped, run, 10.0)
        options = OcpOptions(s_start_m=10.0, s_end_m=210.0, spacing_m=1.0, v0_mps=v0)
        opt = solve_min_time(road, RiderBike(), options, envelope=envelopes["optimal"])
        assert opt.converged
        gaps.append(run.time_s / opt.time_s - 1)
    fastest = int(np.argmin([r.time_s for r in runs]))
    assert min(gaps) > 0
    assert 0.02 < gaps[fastest] < 0.15


def test_bad_line_bands_are_refused_before_ipopt() -> None:
    from ocp.min_time import line_band_on

    s = np.linspace(0.0, 10.0, 11)
    w = np.full(11, 2.0)
    low, high = line_band_on(s, (s, np.full(11, -1.0), np.full(11, 3.0)), w, w)
    assert (low == -1.0).all() and (high == 2.0).all()  # cut to the usable road
    with pytest.raises(ValueError, match="n_low_m <= n_high_m"):
        line_band_on(s, (s, np.ones(11), np.zeros(11)), w, w)
    with pytest.raises(ValueError, match="misses the usable road at s = 0.0 m"):
        line_band_on(s, (s, np.full(11, 3.0), np.full(11, 4.0)), w, w)
    with pytest.raises(ValueError, match="line_band covers s = 2.0..12.0 m"):
        line_band_on(s, (s + 2.0, np.zeros(11), np.zeros(11)), w, w)


def test_windows_give_the_whole_course_optimum(l218_solution, envelopes) -> None:
    # l218-like in 400 m windows (200 m overlaps) against one NLP on the same 1,000 nodes
    road, whole = l218_solution
    progress: list[str] = []
    options = OcpOptions(nodes=1000, window_m=400.0, window_overlap_m=200.0)
    sol = solve_min_time(road, RiderBike(), options, envelope=envelopes["optimal"], progress=progress.append)
    assert sol.converged, sol.status
    assert sol.extra["windows"] == len(progress) >= 4
    np.testing.assert_array_equal(sol.s_m, whole.s_m)
    assert sol.time_s == pytest.approx(whole.time_s, rel=1e-4)
    assert np.abs(sol.n_m - whole.n_m).max() < 0.05
    assert np.abs(sol.v_mps - whole.v_mps).max() < 0.05
    # the handovers are seamless: the windows agree where they overlap
    assert max(sol.extra["window_overlap_dv_mps"]) < 0.05
    assert np.abs(np.diff(sol.v_mps)).max() <= np.abs(np.diff(whole.v_mps)).max() + 0.02


def test_windows_report_the_window_that_failed(envelopes) -> None:
    road = l218_like()
    options = OcpOptions(nodes=400, window_m=300.0, window_overlap_m=150.0, max_iter=3)
    sol = solve_min_time(road, RiderBike(), options, envelope=envelopes["optimal"])
    assert not sol.converged
    assert sol.status.startswith("window 1/") and "Maximum_Iterations" in sol.status
    with pytest.raises(ValueError, match="window_overlap_m"):
        solve_min_time(
            road, RiderBike(), replace(options, window_overlap_m=200.0), envelope=envelopes["optimal"]
        )


def test_full_power_holds_the_analytic_terminal_speed(envelopes) -> None:
    from tests.descent_env.planning.test_qss import terminal_speed

    rider, grade, length = RiderBike(), 0.03, 300.0
    v_star = terminal_speed(rider, grade)
    road = build_road([straight(length)], name="ramp", grade_profile=[(0, grade)], width_left_m=2,
                      width_right_m=2)  # fmt: skip
    sol = solve_min_time(road, rider, OcpOptions(spacing_m=2.0, v0_mps=v_star), envelope=envelopes["optimal"])
    assert sol.converged, sol.status
    np.testing.assert_allclose(sol.v_mps, v_star, rtol=1e-5)
    assert sol.time_s == pytest.approx(length / v_star, rel=1e-5)
