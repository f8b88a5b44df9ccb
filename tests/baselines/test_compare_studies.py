"""Rollouts, the comparison table and the studies, with known answers: the optimum's row
is the OCP's, its replay comes within 1 %, margins and lower friction never make the
optimum faster, a planner that knows μ finishes everywhere."""

from __future__ import annotations

import json

import numpy as np
import pytest

from baselines.compare import compare
from baselines.controllers import make_controller, solve_for_env
from baselines.executor import LocalExecutor
from baselines.rollout import rollout, summarise
from baselines.studies import margins_study, robustness_study, rollout_task
from descent_env.controllers.heuristic import CenterlineController
from descent_env.env import DescentEnv


@pytest.mark.slow  # 54 s on 2 cores; the replay within 1 %: test_env's replay test; the rows: the tests below
def test_compare_rows_against_the_optimum(tmp_path) -> None:
    result = compare("l218-like", ["heuristic", "ocp"], out=tmp_path)
    rows = {r["controller"]: r for r in result["rows"]}
    best = solve_for_env(DescentEnv(road="l218-like")).time_s
    assert rows["OCP optimum"]["time_s"] == pytest.approx(best, abs=1e-3)
    replay, heuristic = rows["ocp"], rows["heuristic"]
    assert replay["finish_rate"] == 1.0 and 0 <= replay["gap_pct"] < 1.0  # the replay check of issue 5
    assert heuristic["finish_rate"] == 1.0 and heuristic["gap_pct"] > 5.0  # a cautious rider is slower
    assert heuristic["gap_pct"] == pytest.approx(100 * (heuristic["time_s"] / best - 1), abs=0.01)
    assert json.loads((tmp_path / "compare.json").read_text())["rows"][0]["controller"] == "OCP optimum"
    assert (tmp_path / "speed.png").exists() and (tmp_path / "compare.csv").exists()


def test_the_line_controller_rides_its_plan_and_never_beats_the_optimum() -> None:
    """The minimum-curvature line at its quasi-steady speed is a feasible ride, so its plan
    is no faster than the OCP's optimum (an independent method); the feedback tracks it."""
    for road in ("redebus", "l218-like"):
        env = DescentEnv(road=road)
        controller = make_controller("line", env)
        (row,) = rollout(env, controller, 1, seed=0)
        best = solve_for_env(env).time_s
        assert row["finished"] and best <= controller.plan.time_s
        assert row["time_s"] == pytest.approx(controller.plan.time_s, rel=0.02)
    slower = make_controller("line:1.0", env)  # a wider g-g margin costs time
    assert slower.plan.time_s > controller.plan.time_s
    with pytest.raises(ValueError, match="margin must be a number"):
        make_controller("line:fast", env)


def test_planners_plan_on_each_new_procedural_road() -> None:
    env = DescentEnv(procedural=True, procedural_length_m=400.0)
    planners = [make_controller(spec, env) for spec in ("heuristic", "line")]
    for seed in (0, 1):
        env.reset(seed=seed)
        for p in planners:
            p.reset()
        heuristic, line = planners
        fresh = make_controller("line", env).plan.v_mps  # planned from scratch on this road
        assert len(heuristic.v_target) == env.map_road.n_points
        np.testing.assert_array_equal(heuristic.v_target, CenterlineController(env).v_target)
        np.testing.assert_array_equal(line.plan.v_mps, fresh)


def test_rollout_reports_the_episode_and_its_end() -> None:
    env = DescentEnv(road="redebus")
    (row,) = rollout(env, make_controller("heuristic", env), 1, seed=0, trace=True)
    assert row["finished"] and not row["crashed"]
    assert row["return"] == pytest.approx(-row["time_s"], rel=1e-9)  # the return is minus the time
    assert row["trace"]["s_m"][-1] == pytest.approx(env.road.length_m)
    s = summarise([row, {**row, "finished": False, "crashed": True}])
    assert s["finish_rate"] == 0.5 and s["mean_time_s"] == pytest.approx(row["time_s"])


def test_margins_cost_time() -> None:
    rows = margins_study(
        "redebus", gg_margins_mps2=(0.0, 1.2), lateral_margins_m=(0.0, 0.5), executor=LocalExecutor(1)
    )
    t = {(r["gg_margin_mps2"], r["lateral_margin_m"]): r["ocp_time_s"] for r in rows}
    assert t[(0.0, 0.0)] < t[(1.2, 0.0)] < t[(1.2, 0.5)]
    assert t[(0.0, 0.0)] < t[(0.0, 0.5)] < t[(1.2, 0.5)]
    assert all(r["ocp_cost_s"] >= 0 for r in rows)


@pytest.mark.slow  # (two minutes of OCP solves; python -m pytest -m slow)
def test_robustness_against_the_true_friction(tmp_path) -> None:
    rows = robustness_study(
        "l218-like",
        {"open loop": "ocp-open", "re-solved": "ocp-resolve"},
        mus=(0.6, 0.75, 0.9),
        executor=LocalExecutor(1),
        out=tmp_path,
    )
    by = {(r["controller"], r["mu"]): r for r in rows}
    optimal = [by[("re-solved", mu)]["optimal_time_s"] for mu in (0.6, 0.75, 0.9)]
    assert optimal[0] > optimal[1] > optimal[2]  # more grip, faster
    for mu in (0.6, 0.75, 0.9):  # knowing μ, the replay finishes near the optimum
        r = by[("re-solved", mu)]
        assert r["finish_rate"] == 1.0 and 0 <= r["time_loss_s"] < 0.01 * r["optimal_time_s"]
    # the plan for μ = 0.75 asks for grip that μ = 0.6 does not have: the envelope clips it,
    # and open loop the rider cannot stay on the line
    assert by[("open loop", 0.6)]["finish_rate"] == 0.0
    assert (tmp_path / "robustness.png").exists()


def test_robustness_plans_the_mpc_at_the_planning_mu() -> None:
    # the env's rider is the true one in the study: an mpc spec must be told the plan's μ
    from baselines.controllers import check_spec
    from baselines.studies import mpc_planned_at

    for spec, want in (("mpc", "mpc:model_mu=0.75"), ("mpc:200", "mpc:horizon_m=200,model_mu=0.75"),
                       ("mpc:replan_every=1", "mpc:replan_every=1,model_mu=0.75"),
                       ("mpc:model_mu=0.6", "mpc:model_mu=0.6"), ("mpc-adaptive", "mpc-adaptive"),
                       ("line", "line")):  # fmt: skip
        assert mpc_planned_at(spec, 0.75) == want
        check_spec(want)


@pytest.mark.ray
def test_local_processes_and_ray_give_the_serial_results(request: pytest.FixtureRequest) -> None:
    tasks = [{"env_kwargs": {"road": "redebus"}, "controller": "heuristic", "seed": k} for k in range(2)]
    serial = LocalExecutor(1).map(rollout_task, tasks)
    assert LocalExecutor(2).map(rollout_task, tasks) == serial
    request.getfixturevalue("local_ray")  # skips here, after the local checks, without Ray
    from baselines.executor import RayExecutor

    assert RayExecutor().map(rollout_task, tasks) == serial


def test_rollout_cli_json(capsys: pytest.CaptureFixture[str]) -> None:
    from descent_env.cli import main

    assert main(["rollout", "redebus", "--controller", "heuristic", "--episodes", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["episodes"] == 2 and len(out["per_episode"]) == 2 and out["finish_rate"] == 1.0
    assert out["mean_time_s"] == pytest.approx(out["per_episode"][0]["time_s"])
    assert main(["rollout", "redebus", "--controller", "sb3:/no/such/run"]) == 2
    assert "no such run folder or model file" in capsys.readouterr().err


@pytest.mark.slow  # (50 s of OCP solves on surveyed maps; the benchmark's -gps2 tasks ride noisy maps in CI)
def test_noisy_road_data_costs_the_planners_time(tmp_path) -> None:
    # plans made on a GPS survey (2 m error) and replayed on the true road: no better than
    # the optimum on the true road, and worse than the plan made on it
    kwargs = {"mus": (0.75,), "executor": LocalExecutor(1), "out": tmp_path}
    exact = robustness_study("l218-like", {"closed": "ocp"}, **kwargs)[0]
    rows = robustness_study("l218-like", {"closed": "ocp"}, survey_noise_m=2.0, survey_seeds=(0, 1), **kwargs)
    assert [r["survey_seed"] for r in rows] == [0, 1] and all(r["survey_noise_m"] == 2.0 for r in rows)
    for r in rows:
        assert r["optimal_time_s"] == pytest.approx(exact["optimal_time_s"])  # the reference: the true road
        assert r["finish_rate"] == 1.0 and r["time_loss_s"] > exact["time_loss_s"] + 0.2
    assert rows[0]["time_s"] != rows[1]["time_s"]  # two surveys, two maps
    assert (tmp_path / "ocp_plan_mu0.75_survey2m_seed1.npz").exists()
