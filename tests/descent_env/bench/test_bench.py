"""The benchmark: its tasks and ids, the stored optima's hashes, one evaluation entry that
scores a policy exactly as riding it by hand does."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import descent_env  # noqa: F401  (registers the ids)
from descent_env.bench import evaluate, tasks
from descent_env.bench.optima import checked_optimum, stored_optima
from descent_env.bench.suite import MU_DROP, task
from descent_env.cli import main

POLICY = (Path(__file__).resolve().parents[3] / "examples" / "my_policy.py").read_text()


def test_splits_ids_and_conditions() -> None:
    names = {t.name for t in tasks(split="test")}
    assert {"redebus", "sa-calobra", "arcalis", "mount-panorama", "redebus-mu80", "sa-calobra-gps2"} <= names
    assert not names & {t.name for t in tasks(split="train")}
    env = gym.make(task("descent-v1", "redebus-mu80").gym_id("descent-v1")).unwrapped
    assert env.envelope.rider.mu == pytest.approx(MU_DROP * task("descent-v1", "redebus").true_rider.mu)
    noisy = gym.make("descent_env/Bench-redebus-gps2-v1").unwrapped
    assert noisy.config.survey_noise_m == 2.0 and noisy.map_road is not noisy.road
    with pytest.raises(ValueError, match="split 'val'"):
        tasks(split="val")


def test_every_optimum_is_stored_for_its_task_as_it_is_now() -> None:
    stored = stored_optima("descent-v1")
    for t in tasks():
        optimum, why = checked_optimum(t, stored.get(t.name))
        assert (optimum is not None) == t.has_optimum, (t.name, why)
    hashes = {t.name: t.content_hash() for t in tasks()}
    assert len(set(hashes.values())) == len(hashes)  # a condition, a μ, a road: each its own task
    # the variants' optima: a GPS-noisy map changes what the rider sees, not the road's optimum;
    # a wet road is slower
    assert stored["redebus-gps2"]["optimal_time_s"] == stored["redebus"]["optimal_time_s"]
    assert stored["redebus-mu80"]["optimal_time_s"] > stored["redebus"]["optimal_time_s"]


def test_a_changed_task_reports_no_gap() -> None:
    t = task("descent-v1", "redebus")
    record = {**stored_optima("descent-v1")["redebus"], "hash": "0" * 16}
    optimum, why = checked_optimum(t, record)
    assert optimum is None and "another version of the task" in why


def test_a_file_policy_scores_what_riding_it_by_hand_gives(tmp_path) -> None:
    path = tmp_path / "my_policy.py"  # written outside the repository
    path.write_text(POLICY)
    result = evaluate(f"{path}:policy", split="train", episodes=2)
    namespace: dict = {}
    exec(POLICY, namespace)
    stored = stored_optima("descent-v1")
    for row in result["tasks"]:
        t = task("descent-v1", row["task"])
        env = gym.make(t.gym_id("descent-v1"))
        times, scores = [], []
        for k in range(2):
            obs, _ = env.reset(seed=t.seeds[0] + k)
            while True:
                obs, _, terminated, truncated, info = env.step(namespace["policy"](obs))
                if terminated or truncated:
                    break
            if info["finished"]:
                times.append(info["t_s"])
            if t.has_optimum:
                scores.append(stored[t.name]["optimal_time_s"] / info["t_s"] if info["finished"] else 0.0)
        assert row["finish_rate"] == len(times) / 2
        assert row["time_s"] == (np.mean(times) if times else None)
        assert row["score"] == (np.mean(scores) if scores else None)
    assert result["tasks"][0]["finish_rate"] > 0  # the policy rides l218-like: the test compares times


def test_cli_list_and_evaluate(tmp_path, capsys) -> None:
    assert main(["bench", "list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert {r["gym_id"] for r in listed["tasks"]} >= {"descent_env/Bench-arcalis-v1"}
    out = tmp_path / "eval"
    assert main(["bench", "evaluate", "heuristic", "--split", "test", "--json", "--out", str(out),
                 "--workers", "2"]) == 0  # fmt: skip
    result = json.loads(capsys.readouterr().out)
    assert [r["task"] for r in result["tasks"]] == [t.name for t in tasks(split="test")]
    for r in result["tasks"]:
        assert r["optimal_time_s"] > 0
        if r["finish_rate"] == 1:
            assert r["time_s"] > r["optimal_time_s"] and r["score"] == pytest.approx(
                r["optimal_time_s"] / r["time_s"]
            )
        else:
            assert r["score"] < 1
    assert {p.name for p in out.iterdir()} == {"result.json", "result.csv", "result.md", "scores.png"}


@pytest.mark.parametrize(
    ("policy", "match"),
    [
        ("nope", "not a controller, agent, file.py:function or module:function"),
        ("missing.py:f", "missing.py: no such policy file"),
        ("os:no_such_function", "os has no callable 'no_such_function'"),
        ("no_such_module_x:f", "cannot import 'no_such_module_x'"),
        ("line:nan", "line's g-g margin must be a number"),
    ],
)
def test_bad_policies_are_clear_errors(policy: str, match: str, capsys) -> None:
    assert main(["bench", "evaluate", policy]) == 2
    assert match in capsys.readouterr().err


def test_a_policy_may_not_change_its_task() -> None:
    from descent_env.bench.evaluate import PolicySource

    cheat = PolicySource(lambda env: lambda obs: np.zeros(2), {"v0_mps": 25.0})
    with pytest.raises(ValueError, match=r"may set only how it observes and acts .* not \['v0_mps'\]"):
        evaluate(cheat, split="train")


def test_a_moved_road_reports_no_gap() -> None:
    t = task("descent-v1", "redebus")
    record = stored_optima("descent-v1")["redebus"]
    moved = {
        **record,
        "fingerprint": {**record["fingerprint"], "turn_rad": record["fingerprint"]["turn_rad"] * 1.001},
    }
    optimum, why = checked_optimum(t, moved)
    assert optimum is None and "turn_rad" in why
