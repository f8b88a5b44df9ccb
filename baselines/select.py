"""Checkpoint selection: every model a run saved (its checkpoints and its final model)
ridden deterministically on evaluation tasks; the one with the highest total return is
copied to ``RUN/selected/model.zip`` beside ``RUN/selected/selection.json`` (the folder
replaced whole: never one new file beside an old one).

A PPO policy's deterministic ride can flip between a finish and a crash from one
checkpoint to the next (docs/BASELINES.md), so the final model is a lottery ticket; this is
the EvalCallback's best-model rule applied after training, on tasks of the user's choice
(the training road itself, held-out procedural roads), with every evaluation kept. Each
model is ridden as saved, with its actor; on a TD3 run trained with ``eval_target_actor``
each is ridden with its Polyak-averaged target actor instead, the actor that run's
evaluations rode, and the selected file holds it in the actor slot, as ``RUN/best`` does
(:mod:`baselines.target_actor`).

Tasks are env options (as :class:`~descent_env.env.EnvConfig` fields) with a number of
episodes and a seed; the return of an episode is minus its time (crash and stall penalties
included), so the total over tasks ranks finishing first and speed second.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from typing import Any

from baselines.executor import LocalExecutor
from baselines.target_actor import write_averaged
from baselines.train import META, env_kwargs_from_json, env_kwargs_to_json, run_meta
from descent_env.files import replace_folder, work_folder

_TASK_FIELDS = ("env_kwargs", "episodes", "seed", "finish_rate", "mean_time_s", "mean_return")
HELD_OUT_SEED = 30_000  # seeds of held-out procedural episodes (the training pool uses 0..K-1)


def run_models(run: str | Path) -> list[tuple[int, Path]]:
    """(training steps, model file) of each checkpoint of ``run`` and its final model,
    in step order."""
    run = Path(run)
    meta_path = run / META
    if not meta_path.is_file():
        raise FileNotFoundError(f"{meta_path}: not a run folder of descent train")
    models = [
        (int(m.group(1)), p)
        for p in (run / "checkpoints").glob("model_*_steps.zip")
        if (m := re.fullmatch(r"model_(\d+)_steps\.zip", p.name))
    ]
    if (run / "model.zip").is_file():
        models.append((int(json.loads(meta_path.read_text())["timesteps"]), run / "model.zip"))
    if not models:
        raise FileNotFoundError(f"{run}: no checkpoints/model_*_steps.zip and no model.zip")
    return sorted(models)


def _task_options(run: str | Path) -> dict[str, Any]:
    """The env options of ``run``'s training that define its task (rider, margins, step,
    start, procedural ranges, ...), without the choice of road, the randomisation and the
    training's reward shaping."""
    trained = env_kwargs_from_json(json.loads((Path(run) / META).read_text())["env_kwargs"])
    drop = {"road", "procedural", "procedural_pool", "road_pool", "random_start", "mu_range", "qss_shaping"}
    return {k: v for k, v in trained.items() if k not in drop}


def road_task(run: str | Path, road: str) -> dict:
    """The named ``road`` ridden once from its start, by ``run``'s rider and options."""
    kw = _task_options(run) | {"road": road, "random_start": False, "survey_share": 1.0}  # its own survey
    return {"env_kwargs": env_kwargs_to_json(kw), "episodes": 1, "seed": 0}


def procedural_task(run: str | Path, episodes: int, seed: int = HELD_OUT_SEED) -> dict:
    """``episodes`` fresh procedural roads of the distribution ``run`` trained on (its
    ranges; none of its pool's roads), each from its start."""
    kw = _task_options(run) | {"procedural": True, "random_start": False}
    return {"env_kwargs": env_kwargs_to_json(kw), "episodes": int(episodes), "seed": int(seed)}


def select_checkpoint(run: str | Path, tasks: list[dict], executor=None) -> dict:
    """Ride every model of ``run`` on ``tasks``; copy the best (highest total return; the
    later model on a tie) to ``run/selected``. Returns the selection (also written as
    ``selection.json``): per model its steps, total return, finishes and per-task results,
    and which actor rode (``"actor"``: ``"saved"``, or ``"averaged"`` on a run trained
    with ``eval_target_actor``)."""
    from baselines.studies import rollout_task

    if not tasks:
        raise ValueError("select_checkpoint: no evaluation tasks given")
    executor = executor or LocalExecutor()
    run, models = Path(run), run_models(run)
    sb3 = run_meta(run).get("sb3_kwargs")  # (checked where each model loads)
    averaged = isinstance(sb3, dict) and sb3.get("eval_target_actor") is True
    work = work_folder(run, ".selected.")  # the pair replaced whole, never one alone
    try:
        ridden = [path for _, path in models]
        if averaged:  # each model's averaged actor in its actor slot, beside a copy of the run's meta
            shutil.copyfile(run / META, work / META)
            ridden = [work / f"averaged_{i}.zip" for i in range(len(models))]
            for (_, path), copy in zip(models, ridden, strict=True):
                write_averaged(path, copy)
        jobs = [{**t, "controller": f"sb3:{path}"} for path in ridden for t in tasks]
        results = executor.map(rollout_task, jobs)
        rows = []
        for i, (steps, path) in enumerate(models):
            mine = results[i * len(tasks) : (i + 1) * len(tasks)]
            if errors := [r["error"] for r in mine if "error" in r]:
                raise RuntimeError(f"{path}: evaluation failed: {errors[0]}")
            rows.append(
                {
                    "steps": steps,
                    "model": str(path),
                    "total_return": sum(r["mean_return"] * r["episodes"] for r in mine),
                    "finished": sum(round(r["finish_rate"] * r["episodes"]) for r in mine),
                    "episodes": sum(r["episodes"] for r in mine),
                    "tasks": [{k: r[k] for k in _TASK_FIELDS} for r in mine],
                }
            )
        i_best = max(range(len(rows)), key=lambda i: (rows[i]["total_return"], rows[i]["steps"]))
        best = rows[i_best]
        selection = {"selected": {k: v for k, v in best.items() if k != "tasks"},
                     "actor": "averaged" if averaged else "saved", "models": rows}  # fmt: skip
        new = work / "selected"
        new.mkdir()
        shutil.copyfile(ridden[i_best], new / "model.zip")
        (new / "selection.json").write_text(json.dumps(selection, indent=2))
        replace_folder(new, run / "selected")
    finally:
        shutil.rmtree(work, ignore_errors=True)  # the averaged copies (the selection moved into place)
    return selection
