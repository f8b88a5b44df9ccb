"""The MPC closed loop against the whole-course optimum of the same road, its options and
specs, the μ estimate against the env's true μ, and its fallbacks."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from descent_env.env import DescentEnv
from descent_env.physics.params import preset
from ocp.mpc import MpcController, MpcOptions, options_from_spec


@pytest.fixture(scope="module")
def bend_road(tmp_path_factory) -> str:
    """200 m downhill at 6 %: a straight, a 15 m bend of 120°, a straight; 5 m wide."""
    from descent_env.road.files import write_tum_ribbon
    from descent_env.road.synthetic import bend, build_road, straight

    road = build_road([straight(70.0), *bend(15.0, 120.0, 10.0), straight(80.0)], name="mpc-bend",
                      grade_profile=[(0, 0.06)], spacing_m=1.0)  # fmt: skip
    path = tmp_path_factory.mktemp("mpc") / "mpc-bend.csv"
    write_tum_ribbon(road, path)
    return str(path)


def _ride(env: DescentEnv, controller) -> dict:
    obs, _ = env.reset(seed=0)
    controller.reset()
    usage = []
    while True:
        obs, _, terminated, truncated, info = env.step(controller(obs))
        usage.append(info["usage"])
        if terminated or truncated:
            return {**info, "max_usage": max(usage)}


def test_closed_loop_time_is_within_half_a_percent_of_the_whole_course_optimum(bend_road) -> None:
    # the reference: one NLP over the whole road from the same start (no horizon, no
    # feedback, no RK4 env), with the MPC's margins; the MPC cannot beat the bare optimum
    from ocp.min_time import OcpOptions, solve_min_time

    env = DescentEnv(road=bend_road)
    options = MpcOptions(horizon_m=100.0)
    mpc = MpcController(env, options)
    end = _ride(env, mpc)
    ocp = OcpOptions(spacing_m=2.0, v0_mps=env.config.v0_mps)
    bare = solve_min_time(env.road, env.config.rider, ocp, envelope=env.base_envelope)
    kept = solve_min_time(env.road, env.config.rider, replace(ocp, gg_margin_mps2=options.gg_margin_mps2,
                          lateral_margin_m=options.lateral_margin_m), envelope=env.base_envelope)  # fmt: skip
    assert bare.converged and kept.converged and end["finished"] and not end["crashed"]
    assert bare.time_s * (1 - 1e-3) <= end["t_s"] <= kept.time_s * 1.005, (end["t_s"], kept.time_s)
    stats = mpc.stats()
    assert stats["failed_solves"] == 0 and stats["fallback_steps"] == 0
    steps = env.road.length_m / env.config.ds_m
    assert stats["solves"] == pytest.approx(steps / options.replan_every, abs=3)


def test_replanning_every_step_or_every_fourth_finishes_near_the_default(bend_road) -> None:
    env = DescentEnv(road=bend_road)
    default = _ride(env, MpcController(env, MpcOptions(horizon_m=100.0)))["t_s"]
    for every in (1, 4):
        mpc = MpcController(env, MpcOptions(horizon_m=100.0, replan_every=every))
        end = _ride(env, mpc)
        assert end["finished"] and end["t_s"] < default * 1.005, (every, end["t_s"], default)
        assert mpc.stats()["solves"] == pytest.approx(env.road.length_m / env.config.ds_m / every, abs=2)


def test_adaptive_mu_is_the_riders_true_mu_and_plans_for_it(bend_road) -> None:
    # the env draws μ; the MPC reads only the observation's envelope reach (entries 3-6)
    env = DescentEnv(road=bend_road, mu_range=(0.5, 0.9))
    mpc = MpcController(env, MpcOptions(horizon_m=100.0, adaptive=True))
    for seed in (1, 2):
        obs, _ = env.reset(seed=seed)
        mpc.reset()
        mpc(obs)
        true_mu = env.envelope.rider.mu
        assert mpc.model_mu == pytest.approx(true_mu, abs=0.006), (mpc.model_mu, true_mu)


def test_on_a_wet_road_adaptation_rides_within_one_percent_of_the_oracle(bend_road) -> None:
    # the env's rider has 80 % of the nominal μ (drawn from a one-point range), the MPCs
    # plan with the nominal rider; the oracle is the same MPC told the wet rider, and the
    # whole-course OCP for the wet rider with the same margins bounds both
    from ocp.min_time import OcpOptions, solve_min_time

    nominal = preset("thesis")
    env = DescentEnv(road=bend_road, rider=nominal, mu_range=(0.8 * nominal.mu, 0.8 * nominal.mu))
    options = MpcOptions(horizon_m=100.0, adaptive=True)
    adaptive = _ride(env, MpcController(env, options))
    wet = env.envelope.rider
    assert wet.mu == pytest.approx(0.8 * nominal.mu)
    ocp = OcpOptions(spacing_m=2.0, v0_mps=env.config.v0_mps, gg_margin_mps2=options.gg_margin_mps2,
                     lateral_margin_m=options.lateral_margin_m)  # fmt: skip
    best = solve_min_time(env.road, wet, ocp, envelope=env.base_envelope)  # the wet optimum, same margins
    told = DescentEnv(road=bend_road, rider=wet)  # an MPC told the wet rider: the oracle
    oracle = _ride(told, MpcController(told, replace(options, adaptive=False)))
    assert adaptive["finished"] and oracle["finished"]
    assert adaptive["t_s"] <= oracle["t_s"] * 1.01 and adaptive["t_s"] <= best.time_s * 1.01, (
        adaptive["t_s"], oracle["t_s"], best.time_s)  # fmt: skip
    # planned for the dry road, the same MPC asks for more than the tyres give
    dry = _ride(env, MpcController(env, MpcOptions(horizon_m=100.0)))
    assert dry["crashed"] or dry["t_s"] > adaptive["t_s"]


def test_a_failed_solve_keeps_the_previous_plan_then_the_safe_law_takes_over(bend_road, monkeypatch) -> None:
    env = DescentEnv(road=bend_road)
    mpc = MpcController(env, MpcOptions(horizon_m=100.0))
    obs, _ = env.reset(seed=0)
    mpc.reset()
    for _ in range(5):
        obs, *_ = env.step(mpc(obs))
    plan, start = mpc.plan_end_m, env.s_m - (env.s_m % (2 * env.config.ds_m))  # (its first node)
    monkeypatch.setattr(mpc, "_solved", lambda *args: None)  # every solve from here fails
    first_fallback = None
    while True:
        before = mpc.fallback_steps
        s = env.s_m
        obs, _, terminated, truncated, info = env.step(mpc(obs))
        if mpc.fallback_steps > before and first_fallback is None:
            first_fallback = s
        if terminated or truncated:
            break
    stats = mpc.stats()
    assert stats["failed_solves"] > 0 and stats["fallback_steps"] > 0
    assert mpc.plan_end_m == plan  # the last good plan stays the one in use
    # it was ridden over the first half of its horizon, then the safe law took over
    half = start + 0.5 * (plan - start)
    assert half - env.config.ds_m <= first_fallback + 0.5 * env.config.ds_m <= half + env.config.ds_m
    assert not info["crashed"]


def test_a_grid_that_steps_over_the_tightest_bend_is_refused(bend_road) -> None:
    with pytest.raises(ValueError, match="MpcOptions.spacing_m: 10 m steps over"):
        MpcController(DescentEnv(road=bend_road), MpcOptions(spacing_m=10.0, horizon_m=100.0))


def test_a_late_solve_is_not_used_when_real_time_is_on(bend_road, monkeypatch) -> None:
    import ocp.mpc

    clock = iter(np.arange(0.0, 1e6, 10.0))  # every solve takes 10 s of "wall time"
    monkeypatch.setattr(ocp.mpc, "_clock", lambda: float(next(clock)))
    env = DescentEnv(road=bend_road)
    for realtime, late in ((True, True), (False, False)):
        mpc = MpcController(env, MpcOptions(horizon_m=100.0, realtime=realtime))
        obs, _ = env.reset(seed=0)
        mpc.reset()
        for _ in range(4):
            obs, *_ = env.step(mpc(obs))
        stats = mpc.stats()
        assert stats["late_solves"] == stats["solves"] == 2
        assert (mpc.plan_end_m is None) == late


@pytest.mark.parametrize(
    "field, value",
    [("horizon_m", math.nan), ("horizon_m", 5.0), ("horizon_m", 1e9), ("spacing_m", 0.0),
     ("spacing_m", -1.0), ("spacing_m", math.inf), ("replan_every", 0), ("replan_every", 1.5),
     ("replan_every", True), ("gg_margin_mps2", -0.1), ("lateral_margin_m", math.nan), ("tol", 0.0),
     ("max_iter", 0)],
)  # fmt: skip
def test_options_refuse_bad_values_by_name(field, value) -> None:
    with pytest.raises(ValueError, match=f"MpcOptions.{field}"):
        MpcOptions(**{field: value})


def test_a_planning_mu_off_the_table_is_refused_by_name(bend_road) -> None:
    with pytest.raises(
        ValueError, match=r"model_mu: must lie in the g-g table's μ range \[0.2, 1.4\], got 1.9"
    ):
        MpcController(DescentEnv(road=bend_road), MpcOptions(model_mu=1.9))


def test_specs_parse_a_horizon_or_fields_and_refuse_the_rest() -> None:
    assert options_from_spec("") == MpcOptions()
    assert options_from_spec("200").horizon_m == 200.0
    got = options_from_spec("horizon_m=120,replan_every=2,realtime=True", adaptive=True)
    assert (got.horizon_m, got.replan_every, got.realtime, got.adaptive) == (120.0, 2, True, True)
    for bad, why in (("fast", "neither a horizon"), ("nodes=3", "unknown option"),
                     ("replan_every=two", "must be an integer"), ("horizon_m=nan", "horizon_m"),
                     ("realtime=yes", "must be True or False")):  # fmt: skip
        with pytest.raises(ValueError, match=why):
            options_from_spec(bad)


def test_rollout_json_has_the_solve_figures_at_top_level(capsys) -> None:
    from descent_env.cli import main

    assert main(["rollout", "redebus", "--controller", "mpc:100", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("solve_ms_median", "solve_ms_p95", "solve_ms_max", "realtime_factor_p95", "late_solves",
                "failed_solves"):  # fmt: skip
        assert key in out and out[key] >= 0, key
    assert out["finish_rate"] == 1.0 and out["solve_ms_median"] <= out["solve_ms_p95"] <= out["solve_ms_max"]


def test_the_mpc_refuses_an_env_whose_action_is_a_share_of_the_envelope() -> None:
    with pytest.raises(ValueError, match="envelope_action"):
        MpcController(DescentEnv(road="redebus", envelope_action=True))
