"""Sweeps: the file's checks, a tiny sweep trained, scored (as riding its models by hand
gives), reused and refused; the same on a local Ray; Optuna's search and its pruning."""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from baselines.executor import LocalExecutor
from baselines.sweep import load_sweep, markdown, run_sweep, summarise
from baselines.train import load_agent, train
from descent_env.bench.suite import task, tasks

TINY = """
seeds = [0, 1]
tasks = ["redebus", "redebus-mu80"]
eval_road = "l218-like"
eval_steps = 256

[rows.ppo]
algo = "ppo"
road = "procedural"
timesteps = 512
n_envs = 2
env = { procedural_pool = 4 }
sb3 = { n_steps = 128, batch_size = 64, n_epochs = 2 }
"""

TD3_ROW = '[rows.td3]\nalgo = "td3"\nroad = "procedural"\ntimesteps = 512\n'


def _file(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "change, message",
    [
        ("seeds = [0, 0]", "seeds repeat"),
        ('tasks = ["l218-like"]', "not a scored task of descent-v1 test"),
        ('split = "dev"', "split 'dev'"),
        ("episodes = 0", "episodes: must lie in"),
        ('model = "last"', "rows.ppo.model: 'last'"),
        (
            '[rows.ppo]\nroad = "l218-like"\nmodel = "selected"',
            "rows.ppo.model: 'selected' chooses on held-out",
        ),
        ("colour = 1", "unknown field(s) ['colour']"),
        ('[rows.ppo]\nalgo = "a2c"', "rows.ppo.algo: 'a2c'"),
        ('[rows.ppo]\nroad = "redebus"', "rows.ppo.road: 'redebus' is not a train task"),
        ("[rows.ppo]\ntimesteps = nan", "rows.ppo.timesteps: must be an integer, got nan"),
        ("[rows.ppo]\ntimesteps = -5", "rows.ppo.timesteps: must lie in"),
        ("[rows.ppo]\nn_envs = 0", "rows.ppo.n_envs"),
        ('[rows.ppo]\nenv = { road_pool = ["sa-calobra"] }', "rows.ppo.env.road_pool: 'sa-calobra'"),
        ('[rows.ppo]\nenv = { rider = "fast" }', "rows.ppo.env: unknown field(s) ['rider']"),
        ("[rows.ppo]\nenv = { procedural = false }", "rows.ppo.env: unknown field(s) ['procedural']"),
        ("[rows.ppo]\nenv = { ds_m = -2.0 }", "rows.ppo.env: EnvConfig.ds_m"),
        ("[rows.ppo]\nsb3 = { learning_rat = 0.1 }", "rows.ppo.sb3: unknown field(s) ['learning_rat']"),
        (
            "[rows.ppo]\nsb3 = { action_noise_std = 0.1 }",
            "rows.ppo.sb3.action_noise_std: is for SAC and TD3",
        ),
        ("[rows.ppo]\nsb3 = { gamma = inf }", "rows.ppo.sb3.gamma: must be a finite number, got inf"),
        (
            TD3_ROW + "sb3 = { policy_kwargs = { n_critics = 0 } }",
            "rows.td3.sb3.policy_kwargs.n_critics: must lie in [1, 32], got 0",
        ),
        ('[rows."a b"]\nalgo = "ppo"', "a row's name is a folder name"),
        (
            TD3_ROW + 'sb3 = { action_noise_std = "lin_x" }',
            "rows.td3.sb3.action_noise_std 'lin_x': give a number or 'lin_<start>'",
        ),
        (
            TD3_ROW + 'sb3 = { action_noise_std = "lin_3" }',
            "rows.td3.sb3.action_noise_std: must lie in",
        ),
        (
            TD3_ROW + "sb3 = { action_noise_beta = 1.0 }",
            "rows.td3.sb3.action_noise_beta: colours a constant noise; give action_noise_std as a number",
        ),
        (
            TD3_ROW + "sb3 = { normalize_reward = 1 }",
            "rows.td3.sb3.normalize_reward: must be true or false, got 1",
        ),
        ("[rows.ppo]\nrestarts = 0", "rows.ppo.restarts: must lie in [1, 64], got 0"),
        ("[rows.ppo]\nrestarts = 2.5", "rows.ppo.restarts: must be an integer, got 2.5"),
        ("[rows.ppo]\nrestarts = 100", "rows.ppo.restarts: must lie in [1, 64], got 100"),
        ("[rows.ppo]\nrestarts = nan", "rows.ppo.restarts: must be an integer, got nan"),
        ("[rows.ppo]\nrestarts = true", "rows.ppo.restarts: must be an integer, got True"),
        ('model = "final"\n[rows.ppo]\nrestarts = 2', "rows.ppo.restarts: a seed's restarts are chosen on"),
        ("eval_steps = 1024\n[rows.ppo]\nrestarts = 2", "eval_steps 1024 > timesteps 512 evaluates none"),
    ],
)
def test_a_bad_sweep_file_is_refused_by_field_and_value(tmp_path, change, message) -> None:
    head, _, row = TINY.partition("[rows.ppo]")
    if not change.startswith("[rows") and "\n[rows.ppo]\n" in change:  # a sweep's field and a row's
        key, _, line = change.partition("\n[rows.ppo]\n")
        head = "\n".join(x for x in head.splitlines() if not x.startswith(key.split(" = ")[0] + " "))
        text = f"{key}\n{head}[rows.ppo]{row}{line}\n"
    elif change.startswith("[rows"):
        table, _, line = change.partition("\n")
        body = "\n".join(x for x in row.splitlines() if not x.startswith(line.split(" = ")[0] + " "))
        text = head + (f"{table}\n{line}\n{body}" if table == "[rows.ppo]" else f"{table}\n{line}\n")
    else:
        key = change.split(" = ")[0]
        head = "\n".join(x for x in head.splitlines() if not x.startswith(key + " "))
        text = f"{change}\n{head}[rows.ppo]{row}"
    path = _file(tmp_path, text)
    with pytest.raises(ValueError) as e:
        load_sweep(path)
    assert str(path) in str(e.value) and message in str(e.value), str(e.value)


def test_the_leaderboard_sweep_trains_on_train_and_scores_every_test_task() -> None:
    sweep = load_sweep(Path(__file__).resolve().parents[2] / "sweeps" / "descent-v1.toml")
    assert {r.name for r in sweep.rows} == {
        "ppo",
        "residual-ppo",
        "residual-ppo-m05",
        "residual-ppo-m05-surveys",
        "sac",
        "td3",
    }
    assert len(sweep.seeds) >= 5
    assert sweep.tasks == tuple(t.name for t in tasks("descent-v1", "test"))
    assert {r.road for r in sweep.rows} <= {t.road for t in tasks("descent-v1", "train")}


def test_not_a_toml_file_and_no_file_are_clear_errors(tmp_path) -> None:
    with pytest.raises(ValueError, match="not a TOML file"):
        load_sweep(_file(tmp_path, "seeds = [0,"))
    with pytest.raises(ValueError, match="no such sweep file"):
        load_sweep(tmp_path / "none.toml")


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweep")
    sweep = load_sweep(_file(folder, TINY))
    return sweep, folder / "out", run_sweep(sweep, folder / "out", LocalExecutor(1))


def test_a_sweep_scores_each_run_as_riding_its_model_by_hand_does(tiny_sweep) -> None:
    sweep, out, result = tiny_sweep
    assert [(r["row"], r["training"]["seed"]) for r in result["runs"]] == [("ppo", 0), ("ppo", 1)]
    for r in result["runs"]:
        agent = load_agent(r["policy"])  # the run's best model on l218-like
        assert Path(r["policy"]).parent.name == "best"
        for row in r["tasks"]:
            t = task("descent-v1", row["task"])
            env = gym.make(t.gym_id("descent-v1")).unwrapped
            obs, _ = env.reset(seed=t.seeds[0])
            while True:
                obs, _, terminated, truncated, info = env.step(agent.act(obs))
                if terminated or truncated:
                    break
            assert row["finish_rate"] == float(info["finished"])
            assert row["crash_s_m"] == ([float(info["s_m"])] if info["crashed"] else [])
    summary = result["rows"][0]
    scores = np.array([[t["score"] for t in r["tasks"]] for r in result["runs"]])
    assert summary["seeds"] == 2 and summary["mean"] == pytest.approx(scores.mean())
    assert summary["iqm_lo"] <= summary["iqm"] <= summary["iqm_hi"]
    for name in ("sweep.json", "runs.csv", "summary.md", "learning_curves.png"):
        assert (out / name).stat().st_size > 0
    assert json.loads((out / "sweep.json").read_text())["rows"] == result["rows"]
    assert len((out / "runs.csv").read_text().splitlines()) == 3
    assert "| ppo | ppo | procedural | 512 | 2 |" in (out / "summary.md").read_text()


def test_the_summary_gives_each_tasks_median_gap_and_the_fastest_and_slowest_seeds(tmp_path) -> None:
    sweep = load_sweep(_file(tmp_path, TINY.replace("seeds = [0, 1]", "seeds = [0, 1, 2]")))

    def run(seed: int, redebus_gap: float | None, mu80_gap: float | None) -> dict:
        def cell(name: str, gap: float | None) -> dict:
            return {"task": name, "score": 0.0 if gap is None else 1 / (1 + gap / 100),
                    "gap_pct": gap, "finish_rate": float(gap is not None)}  # fmt: skip

        cells = [cell("redebus", redebus_gap), cell("redebus-mu80", mu80_gap)]
        return {"row": "ppo", "seed": seed, "restart": 0, "training": {"seed": seed}, "tasks": cells,
                "train_wall_s": 60.0,
                "finish_rate": float(np.mean([c["finish_rate"] for c in cells]))}  # fmt: skip

    result = summarise(sweep, [run(0, 2.0, None), run(1, 6.5, -0.5), run(2, 4.25, None)])
    per_task = result["rows"][0]["per_task"]
    assert per_task["redebus"] == {"finish_rate": 1.0, "gap_pct_median": 4.25,
                                   "gap_pct_min": 2.0, "gap_pct_max": 6.5}  # fmt: skip
    table = markdown(result)
    # one seed finished (faster than the optimum: a sign, not "+-"): no range
    assert "| ppo | 100%, +4.2 % (+2.0 … +6.5) | 33%, -0.5 % |" in table
    assert "fastest … slowest" in table


def test_a_sweep_again_reuses_its_runs_rescores_them_and_refuses_other_settings(
    tiny_sweep, tmp_path, monkeypatch
) -> None:
    sweep, out, first = tiny_sweep
    model = out / "ppo" / "s0" / "model.zip"
    stamp = model.stat().st_mtime_ns
    again = run_sweep(sweep, out, LocalExecutor(1))
    assert again["runs"] == first["runs"] and model.stat().st_mtime_ns == stamp
    fewer = load_sweep(_file(tmp_path, TINY.replace('"redebus", "redebus-mu80"', '"redebus-mu80"')))
    rescored = run_sweep(fewer, out, LocalExecutor(1))
    assert model.stat().st_mtime_ns == stamp  # not trained again
    assert [t["task"] for t in rescored["runs"][0]["tasks"]] == ["redebus-mu80"]
    assert rescored["runs"][0]["tasks"][0] == first["runs"][0]["tasks"][1]
    # a record scored by another release of descent is scored again (the model is kept)
    record = out / "ppo" / "s0" / "sweep_run.json"
    old = json.loads(record.read_text())
    record.write_text(
        json.dumps(old | {"scoring": old["scoring"] | {"descent": "0.0.1"}, "mean_score": -1.0})
    )
    assert (
        run_sweep(fewer, out, LocalExecutor(1))["runs"][0]["mean_score"] == rescored["runs"][0]["mean_score"]
    )
    assert (
        json.loads(record.read_text())["scoring"]["descent"] != "0.0.1" and model.stat().st_mtime_ns == stamp
    )
    # a row that writes defaults out (PPO's γ, EnvConfig's random_start) is the same run
    explicit = TINY.replace('"redebus", "redebus-mu80"', '"redebus-mu80"').replace(
        "n_epochs = 2 }", "n_epochs = 2, gamma = 0.995 }"
    )
    explicit = explicit.replace("procedural_pool = 4 }", "procedural_pool = 4, random_start = false }")
    assert (
        run_sweep(load_sweep(_file(tmp_path, explicit)), out, LocalExecutor(1))["runs"][0]["tasks"]
        == rescored["runs"][0]["tasks"]
    )
    assert model.stat().st_mtime_ns == stamp
    longer = load_sweep(_file(tmp_path, TINY.replace("timesteps = 512", "timesteps = 1024")))
    with pytest.raises(ValueError, match="holds a run trained with other timesteps"):
        run_sweep(longer, out, LocalExecutor(1))
    assert model.stat().st_mtime_ns == stamp
    assert json.loads(record.read_text())["trained_as"] == first["runs"][0]["trained_as"]  # kept on rescoring
    # a default changed since the run was trained (an EnvConfig field's): not the same run
    from descent_env.env import EnvConfig

    monkeypatch.setattr(EnvConfig.__dataclass_fields__["max_steps"], "default", 12_345)
    with pytest.raises(ValueError, match=r"holds a run trained with other defaults \(an EnvConfig or SB3"):
        run_sweep(sweep, out, LocalExecutor(1))
    assert model.stat().st_mtime_ns == stamp


def test_a_run_copied_under_another_row_is_that_rows_run_scored_from_its_new_folder(
    tiny_sweep, tmp_path
) -> None:
    """A run folder copied to another row of the same settings (the way to rescore runs under
    a new row) counts for that row, its policy the copy's: it was taken with its old record's
    row and folder, so the new row's table left it out without a word."""
    import shutil

    sweep, out, first = tiny_sweep
    copied = tmp_path / "out"
    shutil.copytree(out / "ppo" / "s0", copied / "again" / "s0")
    text = TINY.replace("seeds = [0, 1]", "seeds = [0]").replace("[rows.ppo]", "[rows.again]")
    result = run_sweep(load_sweep(_file(tmp_path, text)), copied, LocalExecutor(1))
    (run,) = result["runs"]
    assert run["row"] == "again" and run["folder"] == str(copied / "again" / "s0")
    assert Path(run["policy"]).is_relative_to(copied / "again" / "s0")
    assert result["rows"][0]["seeds"] == 1 and result["rows"][0]["failed"] == 0
    assert run["tasks"] == first["runs"][0]["tasks"]  # the same model, scored alike
    assert run["trained_as"] == first["runs"][0]["trained_as"]  # not trained again


def test_a_selected_row_scores_what_descent_select_keeps_on_held_out_procedural_roads(
    tmp_path, monkeypatch
) -> None:
    """Plumbing: the run's RUN/selected is descent select's choice on SELECT_ROADS held-out
    procedural roads, and that file is what the sweep scores."""
    import baselines.sweep as sweep_module
    from baselines.select import HELD_OUT_SEED

    monkeypatch.setattr(sweep_module, "SELECT_ROADS", 3)
    text = TINY.replace("seeds = [0, 1]", "seeds = [0]").replace('"redebus", "redebus-mu80"', '"redebus"')
    result = run_sweep(load_sweep(_file(tmp_path, text + 'model = "selected"\n')), tmp_path / "out",
                       LocalExecutor(1))  # fmt: skip
    (run,) = result["runs"]
    folder = Path(run["folder"])
    assert run["policy"] == str(folder / "selected" / "model.zip")
    selection = json.loads((folder / "selected" / "selection.json").read_text())
    assert len(selection["models"]) == 11 and all(m["episodes"] == 3 for m in selection["models"])
    assert {t["seed"] for m in selection["models"] for t in m["tasks"]} == {HELD_OUT_SEED}
    chosen = Path(selection["selected"]["model"]).read_bytes()
    assert (folder / "selected" / "model.zip").read_bytes() == chosen


def test_a_run_recorded_before_a_neutral_envconfig_field_is_the_same_run() -> None:
    from baselines.sweep import NEUTRAL_ADDITIONS, _as_trained, _digest, _trained_otherwise

    training = {"algo": "ppo", "road": "redebus", "timesteps": 512, "sb3": {}, "env": {}, "n_envs": 1}
    as_trained = _as_trained(training)
    assert set(NEUTRAL_ADDITIONS) <= set(as_trained["env"])
    before = as_trained | {"env": {k: v for k, v in as_trained["env"].items() if k not in NEUTRAL_ADDITIONS}}
    for digest in (_digest(as_trained), _digest(before)):  # recorded with the field, or before it
        assert _trained_otherwise({"training": training, "trained_as": digest}, training) == []
    old = {"training": training, "trained_as": _digest(before)}
    asks = training | {"env": {"ax_forward_scale_mps2": 1.0}}
    assert _trained_otherwise(old, asks) == ["env"]  # the field set: another run
    other = before | {"env": before["env"] | {"max_steps": 12_345}}
    assert _trained_otherwise({"training": training, "trained_as": _digest(other)}, training) == [
        "defaults (an EnvConfig or SB3 default has changed since it was trained)"
    ]


def test_a_default_written_out_is_the_same_training_as_one_left_out() -> None:
    from baselines.sweep import _as_trained

    base = {"algo": "td3", "road": "procedural", "timesteps": 512, "sb3": {}, "env": {}, "n_envs": None}
    for same in (
        {
            "sb3": {
                "clip_reward": 10.0,
                "critic_layer_norm": False,
                "clip_q_target": False,
                "eval_target_actor": False,
                "learning_starts": 5000,
            }
        },
        {"env": {"preview_m": list(range(0, 151, 10)), "max_steps": None, "road_pool": [], "ds_m": 2}},
        {"n_envs": 4},
    ):
        assert _as_trained(base | same) == _as_trained(base), same
    for other in (
        {"sb3": {"clip_reward": 100.0}},
        {"sb3": {"eval_target_actor": True}},  # the same training, another best model
        {"sb3": {"policy_kwargs": {"net_arch": [64, 64]}}},
        {"env": {"preview_m": [0, 10]}},
        {"n_envs": 8},
        {"algo": "sac"},
    ):
        assert _as_trained(base | other) != _as_trained(base), other


@pytest.mark.ray
def test_a_sweep_on_a_local_ray_gives_the_local_result(tiny_sweep, tmp_path, local_ray) -> None:
    from baselines.executor import RayExecutor

    sweep, _, local = tiny_sweep
    result = run_sweep(sweep, tmp_path / "ray", RayExecutor())
    assert [r["tasks"] for r in result["runs"]] == [r["tasks"] for r in local["runs"]]


def test_the_sweep_command_exits_2_on_a_bad_file_and_lists_a_dry_run_of_all_or_some_rows(
    tmp_path, capsys
) -> None:
    from descent_env.cli import main

    bad = _file(tmp_path, TINY.replace('road = "procedural"', 'road = "arcalis"'))
    assert main(["sweep", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "rows.ppo.road: 'arcalis' is not a train task" in capsys.readouterr().err
    two = TINY + TINY[TINY.index("[rows.ppo]") :].replace("[rows.ppo]", "[rows.longer]").replace(
        "512", "1024"
    )
    good = _file(tmp_path, two)
    assert main(["sweep", str(good), "--out", str(tmp_path / "o"), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "ppo on procedural, 512 steps, seed 1" in out and "4 runs, scored on 2 test tasks" in out
    assert main(["sweep", str(good), "--out", str(tmp_path / "o"), "--dry-run", "--rows", "longer"]) == 0
    out = capsys.readouterr().out
    assert "longer/s1: ppo on procedural, 1,024 steps, seed 1" in out and "ppo/s0" not in out
    assert "2 runs, scored on 2 test tasks" in out
    assert not (tmp_path / "o" / "ppo").exists()
    for rows, message in [("longer,fast", "rows: no row 'fast' (the rows are ppo, longer)"),
                          (",", "--rows: give at least one row name")]:  # fmt: skip
        assert main(["sweep", str(good), "--out", str(tmp_path / "o"), "--rows", rows]) == 2
        assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    "noise", [{"action_noise_std": 0.3}, {"action_noise_std": "lin_0.3"},
              {"action_noise_std": 0.3, "action_noise_beta": 1.0}],
)  # fmt: skip
def test_td3_exploration_noise_is_recorded_and_its_model_loads(tmp_path, noise) -> None:
    run = train("redebus", "td3", 300, 0, tmp_path / "td3", eval_road=None, n_envs=2, progress_bar=False,
                overrides={"learning_starts": 100, **noise}, optimum=False)  # fmt: skip
    meta = json.loads((run / "meta.json").read_text())
    assert {k: meta["sb3_kwargs"][k] for k in noise} == noise
    load_agent(run)
    with pytest.raises(ValueError, match="action_noise_std: must lie in"):
        train(
            "redebus", "sac", 300, 0, tmp_path / "sac", eval_road=None, overrides={"action_noise_std": -1.0}
        )
    with pytest.raises(ValueError, match="for SAC and TD3"):
        train("redebus", "ppo", 300, 0, tmp_path / "ppo", eval_road=None, overrides={"action_noise_std": 0.1})


def test_normalize_reward_and_clip_reward_reach_vecnormalize_plumbing(tmp_path, monkeypatch) -> None:
    """Plumbing: ``normalize_reward`` reaches the VecNormalize choice, ``clip_reward`` its
    clip (SB3's 10 where none is given), and both the run's meta."""
    import stable_baselines3.common.vec_env as sb3_vec

    made: list[tuple[bool, float]] = []

    class Recording(sb3_vec.VecNormalize):
        def __init__(self, venv, **kwargs) -> None:
            made.append((kwargs.get("norm_reward", True), kwargs.get("clip_reward", 10.0)))
            super().__init__(venv, **kwargs)

    monkeypatch.setattr(sb3_vec, "VecNormalize", Recording)
    cases = (  # no evaluation env here: the training env's wrapper only
        ({"normalize_reward": False}, []),
        ({"normalize_reward": True}, [(True, 10.0)]),
        ({"clip_reward": 1000.0}, [(True, 1000.0)]),
    )
    for i, (given, wrapped) in enumerate(cases):
        made.clear()
        overrides = {"learning_starts": 100, **given}
        run = train("redebus", "td3", 200, 0, tmp_path / f"td3-{i}", eval_road=None, n_envs=2,
                    progress_bar=False, overrides=overrides, optimum=False)  # fmt: skip
        assert made == wrapped
        meta = json.loads((run / "meta.json").read_text())["sb3_kwargs"]
        assert meta["normalize_reward"] is bool(wrapped)
        assert meta.get("clip_reward") == (wrapped[0][1] if wrapped else None)
        load_agent(run)
    with pytest.raises(ValueError, match="normalize_reward: must be true or false, got 'no'"):
        train("redebus", "td3", 200, 0, tmp_path / "x", eval_road=None, overrides={"normalize_reward": "no"})


def test_sac_leaves_the_sb3_arguments_it_was_given_as_they_were(tmp_path) -> None:
    """SB3's SAC adds ``use_sde`` to ``policy_kwargs`` in place: a sweep's record of the
    arguments would then differ from its file, and the sweep would refuse its own runs."""
    overrides = {"learning_starts": 100, "policy_kwargs": {"net_arch": [8, 8]}}
    run = train("redebus", "sac", 200, 0, tmp_path / "sac", eval_road=None, n_envs=1, progress_bar=False,
                overrides=overrides, optimum=False)  # fmt: skip
    assert overrides == {"learning_starts": 100, "policy_kwargs": {"net_arch": [8, 8]}}
    assert json.loads((run / "meta.json").read_text())["sb3_kwargs"]["policy_kwargs"] == {"net_arch": [8, 8]}


class _Trial:
    """What the pruning callback needs of an Optuna trial: it prunes at the 2nd report."""

    def __init__(self) -> None:
        self.reports: list[tuple[float, int]] = []

    def report(self, value: float, step: int) -> None:
        self.reports.append((value, step))

    def should_prune(self) -> bool:
        return len(self.reports) >= 2


def test_the_pruner_waits_a_third_of_a_seeds_evaluations() -> None:
    """A trial that trails every earlier one from its first evaluation (an untrained actor
    before its learning starts) is pruned only after the first third of a seed's
    evaluations (20 a seed: after the 6th), and at once past it; in a short trial (4) from
    the 2nd."""
    import optuna

    from baselines.tune import median_pruner

    optuna.logging.set_verbosity(optuna.logging.WARNING)

    def pruned_at(evaluations: int) -> int | None:
        study = optuna.create_study(direction="maximize", pruner=median_pruner(2, evaluations))
        for _ in range(2):  # two earlier trials: -120 s at every evaluation
            trial = study.ask()
            for step in range(1, evaluations + 1):
                trial.report(-120.0, step)
            study.tell(trial, -120.0)
        trial = study.ask()
        for step in range(1, evaluations + 1):
            trial.report(-900.0, step)  # a crash at every evaluation
            if trial.should_prune():
                return step
        return None

    assert pruned_at(20) == 7
    assert pruned_at(4) == 2


def test_a_pruned_trial_stops_training_at_the_evaluation_that_pruned_it(tmp_path) -> None:
    from baselines.tune import _pruning_callback

    trial = _Trial()
    report = _pruning_callback(trial)
    run = train("redebus", "ppo", 2048, 0, tmp_path / "run", eval_road="redebus", eval_freq_steps=256,
                eval_episodes=1, n_envs=2, progress_bar=False, after_eval=report,
                overrides={"n_steps": 64, "batch_size": 64, "n_epochs": 1})  # fmt: skip
    evals = np.load(run / "eval" / "evaluations.npz")
    assert report.pruned and [s for _, s in trial.reports] == [1, 2]
    assert list(evals["timesteps"]) == [256, 512]  # no evaluation after the pruning one
    assert report.best == pytest.approx(evals["results"].mean(axis=1).max())


def test_a_tiny_optuna_search_writes_its_best_and_resumes(tmp_path) -> None:
    pytest.importorskip("optuna")
    from baselines.tune import tune

    kwargs = {
        "trials": 2,
        "timesteps": 256,
        "eval_steps": 128,
        "n_envs": 2,
        "startup_trials": 4,  # (every trial a random draw)
        "road": "procedural",
        "env_kwargs": {"procedural_pool": 4},
    }
    first = tune("ppo", tmp_path, **kwargs)
    assert first["trials"] == 2 and first["complete"] + first["pruned"] + first["failed"] == 2
    best = json.loads((tmp_path / "best.json").read_text())
    assert best == first and math.isfinite(best["value"]) and best["value"] < 0
    assert set(best["sb3"]) >= {"learning_rate", "n_steps", "gamma", "policy_kwargs"}
    again = tune("ppo", tmp_path, **{**kwargs, "trials": 1})  # the same study, one trial more
    assert again["trials"] == 3 and len((tmp_path / "trials.csv").read_text().splitlines()) == 4
    with (tmp_path / "trials.csv").open(newline="") as f:
        drawn = [row["sb3"] for row in csv.DictReader(f)]
    assert len(set(drawn)) == 3  # resumed with the same seed, no trial is drawn twice
    with pytest.raises(ValueError, match="road 'redebus' is not a train task"):
        tune("ppo", tmp_path, road="redebus")
    with pytest.raises(ValueError, match="timeout_s: must"):
        tune("ppo", tmp_path, timeout_s=float("nan"))
    with pytest.raises(ValueError, match="threads: must"):
        tune("ppo", tmp_path, threads=0)


def test_a_search_over_two_seeds_scores_the_mean_of_their_best_evaluations(tmp_path) -> None:
    optuna = pytest.importorskip("optuna")
    from baselines.tune import tune

    kwargs = {"timesteps": 256, "eval_steps": 128, "n_envs": 2, "startup_trials": 1, "road": "procedural",
              "env_kwargs": {"procedural_pool": 4}, "seed": 3}  # fmt: skip
    result = tune("ppo", tmp_path, trials=1, seeds=2, **kwargs)
    trial = tmp_path / "trials" / "0000"
    # the reference: each seed's evaluations as its EvalCallback wrote them to its folder
    evals = [np.load(trial / f"s{k}" / "eval" / "evaluations.npz")["results"].mean(axis=1) for k in (3, 4)]
    bests = [float(e.max()) for e in evals]
    assert result["seed_bests"] == pytest.approx(bests)
    assert result["value"] == pytest.approx(np.mean(bests)) and bests[0] != bests[1]
    assert json.loads((trial / "s4" / "meta.json").read_text())["seed"] == 4
    rows = (tmp_path / "trials.csv").read_text().splitlines()
    assert rows[0].startswith("trial,state,value,seed_bests,") and len(rows) == 2
    # the pruner saw both seeds' evaluations, the second's after the first's
    study = optuna.load_study(study_name="ppo-procedural", storage=f"sqlite:///{tmp_path / 'study.db'}")
    steps = study.trials[0].intermediate_values
    assert list(steps) == list(range(1, len(evals[0]) + len(evals[1]) + 1))
    assert [steps[k] for k in sorted(steps)] == pytest.approx([*evals[0], *evals[1]])
    with pytest.raises(ValueError, match="scores 2 seed\\(s\\) a trial; seeds 1 would mix them"):
        tune("ppo", tmp_path, trials=1, seeds=1, **kwargs)
    with pytest.raises(ValueError, match="seeds: must"):
        tune("ppo", tmp_path / "other", seeds=0)


def test_a_search_on_held_out_procedural_roads_scores_the_mean_over_its_episodes(tmp_path) -> None:
    optuna = pytest.importorskip("optuna")
    from baselines.tune import tune

    kwargs = {"timesteps": 256, "eval_steps": 128, "n_envs": 2, "startup_trials": 1, "road": "procedural",
              "env_kwargs": {"procedural_pool": 4, "procedural_length_m": 300.0}}  # fmt: skip
    result = tune("ppo", tmp_path, trials=1, eval_road="procedural", eval_episodes=3, **kwargs)
    # the reference: the trial's evaluations as its EvalCallback wrote them, three roads each
    results = np.load(tmp_path / "trials" / "0000" / "eval" / "evaluations.npz")["results"]
    assert results.shape == (2, 3)
    assert result["value"] == pytest.approx(results.mean(axis=1).max())
    with pytest.raises(ValueError, match=r'evaluates \{"eval_road": "procedural", "eval_episodes": 3, '):
        tune("ppo", tmp_path, trials=1, eval_road="procedural", eval_episodes=1, **kwargs)
    study = optuna.load_study(study_name="ppo-procedural", storage=f"sqlite:///{tmp_path / 'study.db'}")
    study.set_user_attr("evaluation", None)  # as a study of before eval_episodes
    with pytest.raises(ValueError, match="was scored before eval_episodes, one episode an evaluation"):
        tune("ppo", tmp_path, trials=1, eval_road="procedural", eval_episodes=3, **kwargs)
    for bad in (0, 1.5, float("nan")):
        with pytest.raises(ValueError, match="eval_episodes: must"):
            tune("ppo", tmp_path / "other", eval_episodes=bad)


def test_a_search_tries_an_enqueued_point_first_and_once(tmp_path) -> None:
    pytest.importorskip("optuna")
    from baselines.tune import tune

    kwargs = {"timesteps": 256, "eval_steps": 128, "n_envs": 2, "startup_trials": 2, "road": "procedural",
              "env_kwargs": {"procedural_pool": 4, "procedural_length_m": 300.0}}  # fmt: skip
    point = {"n_steps": 64, "learning_rate": 3e-4, "batch_size": 64, "n_epochs": 5, "gamma": 0.995,
             "gae_lambda": 0.95, "clip_range": 0.2, "ent_coef": 1e-8, "net_arch": "small",
             "log_std_init": -1.0}  # fmt: skip
    tune("ppo", tmp_path, trials=1, enqueue=point, **kwargs)
    tune("ppo", tmp_path, trials=1, enqueue=point, **kwargs)  # the same command again: tried once
    with (tmp_path / "trials.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    # the reference: the runs as train recorded them
    meta = json.loads((tmp_path / "trials" / "0000" / "meta.json").read_text())["sb3_kwargs"]
    assert meta["n_steps"] == 64 and meta["n_epochs"] == 5 and meta["policy_kwargs"]["net_arch"] == [64, 64]
    assert len(rows) == 2 and json.loads(rows[1]["sb3"]) != json.loads(rows[0]["sb3"])
    assert json.loads(rows[0]["params"]) == point  # (the names --enqueue takes)
    for bad, message in (({"lr": 1e-3}, r"\['lr'\] are none of the search's parameters"),
                         ({"n_steps": 300}, "300"), ({"learning_rate": 5e-3}, "learning_rate"),
                         ({"ent_coef": 0.0}, "invalid value for the case log=True"),
                         ([1], "must be a table")):  # fmt: skip
        with pytest.raises(ValueError, match=f"tune: enqueue: .*({message})"):
            tune("ppo", tmp_path / "other", enqueue=bad, **kwargs)
    with pytest.raises(ValueError, match=r"tune: enqueue: \['gamma'\] are fixed \(--sb3\), not searched"):
        tune("ppo", tmp_path / "other", enqueue={"gamma": 0.99}, fixed={"gamma": 0.99}, **kwargs)
    assert not (tmp_path / "other").exists()


def test_a_search_trains_every_trial_with_its_fixed_arguments_and_keeps_them(tmp_path) -> None:
    pytest.importorskip("optuna")
    from baselines.tune import tune

    kwargs = {"timesteps": 256, "eval_steps": 128, "n_envs": 2, "startup_trials": 1, "road": "procedural",
              "env_kwargs": {"procedural_pool": 4}}  # fmt: skip
    fixed = {"n_steps": np.int64(64), "policy_kwargs": {"net_arch": (16, 16)}}  # (NumPy, a tuple: as JSON)
    result = tune("ppo", tmp_path, trials=1, fixed=fixed, **kwargs)
    assert (
        result["fixed"] == {"n_steps": 64, "policy_kwargs": {"net_arch": [16, 16]}}
        and result["sb3"]["n_steps"] == 64
    )
    # the reference: the trial's run as train recorded it
    meta = json.loads((tmp_path / "trials" / "0000" / "meta.json").read_text())
    assert meta["sb3_kwargs"]["n_steps"] == 64 and meta["sb3_kwargs"]["policy_kwargs"]["net_arch"] == [16, 16]
    with pytest.raises(ValueError, match=r'fixes \{"n_steps": 64.*; fixed \{\} would mix them'):
        tune("ppo", tmp_path, trials=1, **kwargs)
    with pytest.raises(ValueError, match=r"tune: fixed\.learning_rate: .*nan"):
        tune("ppo", tmp_path / "other", fixed={"learning_rate": float("nan")})
    with pytest.raises(ValueError, match=r"tune: fixed: unknown field\(s\) \['n_critics'\]"):
        tune("ppo", tmp_path / "other", fixed={"n_critics": 2})
    with pytest.raises(
        ValueError, match=r"tune: fixed, with the search's draws\.buffer_size: must hold a batch"
    ):
        tune("td3", tmp_path / "other", trials=1, fixed={"buffer_size": 200}, **kwargs)  # (batches 128-512)
    with pytest.raises(ValueError, match=r"tune: fixed\.clip_q_target: clips the targets at 0"):
        tune("td3", tmp_path / "other", fixed={"clip_q_target": True}, env_kwargs={"qss_shaping": True})
    assert not (tmp_path / "other").exists()


def test_descent_tune_refuses_a_bad_fixed_argument_with_exit_status_2(tmp_path, capsys) -> None:
    pytest.importorskip("optuna")
    from descent_env.cli import main

    base = ["tune", "td3", "--out", str(tmp_path / "study"), "--trials", "1"]
    for value, message in (("learning_rate=inf", "tune: fixed.learning_rate 'inf': give a number"),
                           ("policy_kwargs=[1]", "tune: fixed.policy_kwargs: must be a table"),
                           ("tau", "--sb3 'tau': expected NAME=VALUE")):  # fmt: skip
        assert main([*base, "--sb3", value]) == 2
        assert message in capsys.readouterr().err
    for value in ("0", "nan", "2.5", "1e6"):
        assert main([*base, "--eval-episodes", value]) == 2
        assert "--eval-episodes" in capsys.readouterr().err
    for value in ("[1]", '{"learning_rate": NaN}', '{"learning_rate": 1e999}', "{", '{"tau": 9}'):
        assert main([*base, "--enqueue", value]) == 2
        assert re.search("--enqueue|tune: enqueue", capsys.readouterr().err)
    assert list((tmp_path / "study").iterdir()) == []  # (the CLI makes --out; no study in it)


@pytest.mark.parametrize("stop", [SystemExit(143), KeyboardInterrupt()], ids=["sigterm", "ctrl-c"])
def test_a_search_stopped_in_a_trial_marks_it_failed_not_running(tmp_path, monkeypatch, stop) -> None:
    """SIGTERM reaches a trial as the CLI's SystemExit, which Optuna does not catch: the
    trial would stay RUNNING in the study for good (a trial still under way, to the
    sampler and to trials.csv). Stopped either way, the search ends with the same exception
    (the exit status 143, or 130 for Ctrl-C), the trial FAIL in the study and in
    trials.csv."""
    optuna = pytest.importorskip("optuna")
    import baselines.train
    from baselines.tune import tune

    def stopped(*args, **kwargs):
        raise stop

    monkeypatch.setattr(baselines.train, "train", stopped)
    with pytest.raises(type(stop)) as raised:
        tune("ppo", tmp_path, trials=2, timesteps=256, eval_steps=128, n_envs=2, road="procedural")
    if isinstance(stop, SystemExit):
        assert raised.value.code == 143
    study = optuna.load_study(study_name="ppo-procedural", storage=f"sqlite:///{tmp_path / 'study.db'}")
    assert [t.state.name for t in study.trials] == ["FAIL"]
    rows = (tmp_path / "trials.csv").read_text().splitlines()
    assert len(rows) == 2 and rows[1].startswith("0,FAIL,")


@pytest.mark.parametrize(("omp", "expected"), [("3", 3), ("1", 1), ("4,2", 4), (" 2 ", 2), (None, "cores"),
                                               ("", "cores"), ("0", "cores"), ("x", "cores"), ("²", "cores"),
                                               ("-1", "cores")])  # fmt: skip
def test_a_sweeps_threads_are_omp_num_threads_where_it_is_a_number_else_the_cores(monkeypatch, omp, expected):
    import os

    from baselines.sweep import cpu_threads

    if omp is None:
        monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    else:
        monkeypatch.setenv("OMP_NUM_THREADS", omp)
    assert cpu_threads() == (os.cpu_count() if expected == "cores" else expected)


@pytest.mark.parametrize(("omp", "processes", "threads"), [("1", 1, 1), ("4", 2, 2), ("4", 8, 1)])
def test_a_sweeps_runs_share_omp_num_threads_among_its_processes(
    monkeypatch, tmp_path, omp, processes, threads
):
    from baselines.sweep import load_sweep, run_sweep

    class Gathered(Exception):
        pass

    class Executor:  # takes the jobs and stops the sweep before any training
        def __init__(self) -> None:
            self.processes = processes

        def map(self, fn, jobs):
            raise Gathered(jobs)

    monkeypatch.setenv("OMP_NUM_THREADS", omp)
    with pytest.raises(Gathered) as gathered:
        run_sweep(load_sweep(_file(tmp_path, TINY)), tmp_path / "out", Executor())
    assert {job["threads"] for job in gathered.value.args[0]} == {threads}


def test_a_row_of_restarts_trains_each_seeds_own_run_and_another_and_keeps_the_better_evaluated(
    tiny_sweep, tmp_path, capsys
) -> None:
    """Restart 0 is the seed's own run (the tiny sweep's, to the score); restart 1 another
    seed's stream; the kept run is the one whose evaluations (read here from its
    evaluations.npz) were best, and the wall time is both runs'."""
    from baselines.sweep import restart_seed
    from descent_env.cli import main

    _, _, plain = tiny_sweep
    text = TINY.replace("seeds = [0, 1]", "seeds = [0]") + "restarts = 2\n"
    path = _file(tmp_path, text)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--dry-run"]) == 0
    listed = capsys.readouterr().out
    other = restart_seed(0, 1)
    assert other not in (0, 1) and restart_seed(1, 1) not in (0, 1, other)
    assert f"ppo/s0-r1: ppo on procedural, 512 steps, seed {other} (restart 1 of seed 0)" in listed
    assert "2 runs, scored on 2 test tasks" in listed
    result = run_sweep(load_sweep(path), tmp_path / "out", LocalExecutor(1))
    own, again = result["runs"]
    assert Path(own["folder"]) == tmp_path / "out" / "ppo" / "s0"
    assert Path(again["folder"]) == tmp_path / "out" / "ppo" / "s0-r1"
    assert (own["seed"], own["restart"], own["training"]["seed"]) == (0, 0, 0)
    assert (again["seed"], again["restart"], again["training"]["seed"]) == (0, 1, other)
    assert own["tasks"] == plain["runs"][0]["tasks"]  # the seed's own run, trained alike

    def best(run: dict) -> float:
        with np.load(Path(run["folder"]) / "eval" / "evaluations.npz") as e:
            return float(e["results"].mean(axis=1).max())

    kept = own if best(own) >= best(again) else again
    assert [r["kept"] for r in result["runs"]] == [r is kept for r in (own, again)]
    (row,) = result["rows"]
    assert row["seeds"] == 1 and row["restarts"] == 2 and row["failed"] == 0
    assert row["mean"] == pytest.approx(np.mean([t["score"] for t in kept["tasks"]]))
    assert row["train_wall_s_median"] == pytest.approx(own["train_wall_s"] + again["train_wall_s"])
    table = (tmp_path / "out" / "summary.md").read_text()
    assert "| ppo | ppo | procedural | 512 | 1, each the best of 2 runs |" in table and "(2 runs) |" in table
    lines = list(csv.DictReader((tmp_path / "out" / "runs.csv").open()))
    assert [(x["restart"], x["run_seed"], x["kept"]) for x in lines] == [
        ("0", "0", str(int(kept is own))),
        ("1", str(other), str(int(kept is again))),
    ]
    # the seed's own run recorded before restarts (no seed, restart, eval_best): reused, and ranked
    # on its evaluations as a new record is
    record = Path(own["folder"]) / "sweep_run.json"
    old = json.loads(record.read_text())
    record.write_text(json.dumps({k: v for k, v in old.items() if k not in ("seed", "restart", "eval_best")}))
    stamp = (Path(own["folder"]) / "model.zip").stat().st_mtime_ns
    again_result = run_sweep(load_sweep(path), tmp_path / "out", LocalExecutor(1))
    assert [r["kept"] for r in again_result["runs"]] == [r["kept"] for r in result["runs"]]
    assert again_result["runs"][0]["eval_best"] == pytest.approx(best(own))
    assert (Path(own["folder"]) / "model.zip").stat().st_mtime_ns == stamp  # not trained again


def test_a_runs_best_evaluation_leaves_out_a_nan_and_is_none_without_one(tmp_path) -> None:
    from baselines.sweep import eval_best

    (tmp_path / "eval").mkdir()
    assert eval_best(tmp_path) is None
    np.savez(tmp_path / "eval" / "evaluations.npz", results=np.array([[-120.0, -118.0], [np.nan, -90.0]]))
    assert eval_best(tmp_path) == -119.0
    np.savez(tmp_path / "eval" / "evaluations.npz", results=np.zeros((0, 1)))
    assert eval_best(tmp_path) is None


def test_each_seed_keeps_its_best_evaluated_restart_the_first_of_a_tie_and_none_that_failed(tmp_path):
    sweep = load_sweep(
        _file(tmp_path, TINY.replace("seeds = [0, 1]", "seeds = [0, 1, 2, 3]") + "restarts = 2\n")
    )

    def run(seed: int, restart: int, evaluated: float | None, score: float | None) -> dict:
        base = {"row": "ppo", "seed": seed, "restart": restart, "training": {"seed": 100 * seed + restart}}
        if score is None:
            return base | {"error": "RuntimeError: diverged"}
        cells = [{"task": n, "score": score, "gap_pct": 100 / score - 100, "finish_rate": 1.0}
                 for n in ("redebus", "redebus-mu80")]  # fmt: skip
        return base | {
            "tasks": cells,
            "eval_best": evaluated,
            "train_wall_s": 60.0 + restart,
            "finish_rate": 1.0,
        }

    records = [run(0, 0, -120.0, 0.80), run(0, 1, -110.0, 0.90),  # the second evaluated better
               run(1, 0, None, 0.95), run(1, 1, -130.0, 0.70),  # none evaluated: ranked last
               run(2, 0, -100.0, 0.85), run(2, 1, -100.0, 0.99),  # a tie: the seed's own run
               run(3, 0, -90.0, None), run(3, 1, -140.0, 0.60)]  # its own run failed  # fmt: skip
    result = summarise(sweep, records)
    assert [r["kept"] for r in result["runs"]] == [False, True, False, True, True, False, False, True]
    (row,) = result["rows"]
    assert row["seeds"] == 4 and row["failed"] == 1
    assert row["mean"] == pytest.approx(np.mean([0.90, 0.70, 0.85, 0.60]))
    assert row["train_wall_s_median"] == pytest.approx(121.0)  # 121, 121, 121 and 61 s a seed
