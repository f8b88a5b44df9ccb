"""Checkpoint selection: the best saved model by its rides, re-ridden independently."""

from __future__ import annotations

import json

import numpy as np
import pytest

from baselines.controllers import env_for, make_controller
from baselines.executor import LocalExecutor
from baselines.rollout import rollout
from baselines.select import procedural_task, road_task, run_models, select_checkpoint
from baselines.train import load_agent, train


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("select")
    tiny = {"n_steps": 64, "batch_size": 64, "n_epochs": 2}
    ranges = {"procedural_radius_m": (6.0, 60.0)}
    return train("redebus", "ppo", 512, 1, out, env_kwargs=ranges, eval_road=None, checkpoint_freq_steps=128,
                 n_envs=2, progress_bar=False, overrides=tiny)  # fmt: skip


def test_the_selected_model_is_the_one_that_rides_best(run) -> None:
    models = run_models(run)
    assert [steps for steps, _ in models] == [128, 256, 384, 512, 512]  # 4 checkpoints, the final model
    tasks = [road_task(run, "redebus"), procedural_task(run, episodes=2)]
    assert tasks[1]["env_kwargs"]["procedural_radius_m"] == [6.0, 60.0]  # the run's distribution
    selection = select_checkpoint(run, tasks)
    # each model ridden again here, directly: the totals and the winner agree
    totals = []
    for _, path in models:
        total = 0.0
        for task in tasks:
            kw = {k: tuple(v) if isinstance(v, list) else v for k, v in task["env_kwargs"].items()}
            env = env_for(f"sb3:{path}", **kw)
            rows = rollout(env, make_controller(f"sb3:{path}", env), task["episodes"], task["seed"])
            total += sum(r["return"] for r in rows)
        totals.append(total)
    np.testing.assert_allclose([r["total_return"] for r in selection["models"]], totals, rtol=1e-9)
    best = selection["selected"]
    assert best["total_return"] == pytest.approx(max(totals)) and best["episodes"] == 3
    saved = json.loads((run / "selected" / "selection.json").read_text())
    assert saved["selected"] == best
    chosen, copy = load_agent(best["model"]), load_agent(run / "selected")
    obs = env_for(f"sb3:{run}", road="redebus").reset(seed=0)[0]
    assert np.array_equal(chosen.act(obs), copy.act(obs))


def test_selection_errors_name_what_is_missing(run, tmp_path, capsys) -> None:
    from descent_env.cli import main

    with pytest.raises(FileNotFoundError, match="meta.json"):
        run_models(tmp_path)
    with pytest.raises(ValueError, match="no evaluation tasks"):
        select_checkpoint(run, [])
    procedural = tmp_path / "procedural"
    procedural.mkdir()
    meta = json.loads((run / "meta.json").read_text())
    meta["env_kwargs"] |= {"procedural": True}
    (procedural / "meta.json").write_text(json.dumps(meta))
    assert main(["select", str(procedural)]) == 2
    assert "trained on procedural roads; give --road or --procedural K" in capsys.readouterr().err


def test_a_selection_killed_before_its_cleanup_leaves_its_work_to_the_next_one(run) -> None:
    import os
    import subprocess
    import sys

    code = f"""
import os
import baselines.select as select
from baselines.executor import LocalExecutor
select.replace_folder = lambda new, final: os._exit(9)  # killed after its rides, before its cleanup
select.select_checkpoint({str(run)!r}, [select.road_task({str(run)!r}, "redebus")], LocalExecutor(1))
"""
    assert subprocess.run([sys.executable, "-c", code], timeout=300).returncode == 9
    (killed,) = [p for p in run.iterdir() if p.name.startswith(".selected.")]
    assert (killed / "selected" / "model.zip").is_file()
    live = run / f".selected.{os.getpid()}.in-use"  # a selection under way in a live process
    live.mkdir()
    select_checkpoint(run, [road_task(run, "redebus")], LocalExecutor(1))
    assert sorted(p.name for p in run.iterdir() if p.name.startswith(".")) == [live.name]
    live.rmdir()
