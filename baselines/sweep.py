"""Sweeps: seeds × rows (an algorithm and its settings) from one TOML file. Each training
run is one task on the executor (local processes by default, a Ray cluster with an
address), trained on the benchmark's ``train`` split only and scored on a split of it
(``test`` by default) through the benchmark's own entry; the runs are gathered into one
table per row with the interquartile mean and bootstrap intervals over seeds × tasks
(:mod:`baselines.stats`), steps, wall time and learning curves.

The file::

    suite = "descent-v1"        # the benchmark suite (default)
    split = "test"              # the split each run is scored on (default)
    seeds = [0, 1, 2, 3, 4]
    episodes = 1                # per task (tasks are deterministic given their seeds)
    # tasks = ["redebus"]       # a subset of the split (default: all of it)
    eval_road = "l218-like"     # the EvalCallback's road during training (a train road)
    eval_steps = 50000          # env steps between its evaluations
    eval_episodes = 1           # episodes of each evaluation
    model = "best"              # "best": the EvalCallback's pick on eval_road; "final";
                                # "selected": descent select's on held-out procedural roads

    [rows.ppo]                  # one row: its name, then what `descent train` takes
    algo = "ppo"
    road = "procedural"         # a train task: l218-like or procedural
    timesteps = 1000000
    n_envs = 16                 # optional
    env = { procedural_pool = 512, random_start = true }   # EnvConfig fields
    sb3 = { learning_rate = "lin_3e-4" }                    # SB3 arguments

A row may also set ``eval_road``, ``eval_steps``, ``eval_episodes``, ``model`` and
``restarts``. ``restarts = K`` (with ``model = "best"``) trains K runs for each seed, and the
seed's result is the one whose EvalCallback evaluated best on ``eval_road`` (the evaluation
that chose its checkpoint; never a scored task's ride): restart 0 is the seed's own run
(folder ``s<seed>``), restart k its run of the seed :func:`restart_seed` gives (``s<seed>-r<k>``),
and a seed's wall time is the sum of its K runs'. ``model =
"selected"`` (a row on the procedural task) scores the checkpoint or final model that
:func:`baselines.select.select_checkpoint` keeps on :data:`SELECT_ROADS` held-out procedural
roads of the run's training distribution (none of its pool's roads, no test road), after
training. Run folders go to
``OUT/<row>/s<seed>``; each finished run writes ``sweep_run.json`` there, and a sweep
run again reuses every run whose training settings are unchanged (a default of descent's
written out or left out alike; re-scoring it when only the scoring or the package's version
changed) and refuses one trained with other settings, or under other defaults (the record
keeps a digest of the training with the defaults of its day filled in); :meth:`Sweep.only`
keeps some of the rows. The table:
``OUT/sweep.json``, ``OUT/runs.csv``, ``OUT/summary.md``, ``OUT/learning_curves.png``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import re
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baselines.hyperparams import ALGOS, algo_defaults
from baselines.sb3_args import check_sb3_kwargs, check_sb3_with_env, with_defaults
from descent_env.bench.suite import DEFAULT_SUITE, SPLITS, TEST, TRAIN, tasks
from descent_env.cli import package_version
from descent_env.errors import check_known_fields, check_number
from descent_env.files import csv_text, write_atomic

RUN_RECORD = "sweep_run.json"
MODELS = ("best", "final", "selected")
#: held-out procedural roads a ``model = "selected"`` run's checkpoints are chosen on
SELECT_ROADS = 30
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
_EVAL_KEYS = ("eval_road", "eval_steps", "eval_episodes", "model")
_SWEEP_KEYS = {"suite", "split", "seeds", "episodes", "tasks", "rows", *_EVAL_KEYS}
_ROW_KEYS = {"algo", "road", "timesteps", "n_envs", "env", "sb3", "restarts", *_EVAL_KEYS}
#: the most runs a row's seed may choose among
MAX_RESTARTS = 64
#: EnvConfig fields a row may not set: the task gives the road (procedural or not) and the rider
_TASK_FIELDS = {"road", "rider", "procedural"}


@dataclass(frozen=True)
class Row:
    """One row of a sweep: an algorithm trained with these settings, once per seed."""

    name: str
    algo: str
    road: str  # a train task of the suite
    timesteps: int
    env: tuple[tuple[str, Any], ...] = ()
    sb3: tuple[tuple[str, Any], ...] = ()
    n_envs: int | None = None
    eval_road: str = "l218-like"
    eval_steps: int = 50_000
    eval_episodes: int = 1
    model: str = "best"
    restarts: int = 1

    def training(self, suite: str, seed: int) -> dict[str, Any]:
        """What one run is trained with (JSON values): a run with the same is reused."""
        return {"suite": suite, "algo": self.algo, "road": self.road, "timesteps": self.timesteps,
                "seed": seed, "env": dict(self.env), "sb3": dict(self.sb3), "n_envs": self.n_envs,
                "eval_road": self.eval_road, "eval_steps": self.eval_steps,
                "eval_episodes": self.eval_episodes}  # fmt: skip


@dataclass(frozen=True)
class Sweep:
    source: str
    rows: tuple[Row, ...]
    seeds: tuple[int, ...]
    suite: str = DEFAULT_SUITE
    split: str = TEST
    episodes: int = 1
    tasks: tuple[str, ...] = ()  # the scored tasks (all of the split when loaded)

    def only(self, names: list[str]) -> Sweep:
        """The sweep of the rows ``names`` alone (in the file's order): a ``ValueError`` that
        names the file and the row for a name the file has no row of."""
        known = [r.name for r in self.rows]
        for name in names:
            if name not in known:
                raise ValueError(f"{self.source}: rows: no row {name!r} (the rows are {', '.join(known)})")
        return dataclasses.replace(self, rows=tuple(r for r in self.rows if r.name in names))

    def jobs(self, out: Path) -> list[dict[str, Any]]:
        """One task for the executor per row × seed × restart (plain values; the sweep adds
        each run's torch ``threads``)."""
        release = package_version()
        return [
            {
                "row": r.name,
                "seed": s,
                "restart": k,
                "folder": str(out / r.name / (f"s{s}" if k == 0 else f"s{s}-r{k}")),
                "training": r.training(self.suite, restart_seed(s, k)),
                "scoring": {
                    "split": self.split,
                    "tasks": list(self.tasks),
                    "episodes": self.episodes,
                    "model": r.model,
                    # a run scored by another release is scored again (its tasks' maps,
                    # the evaluation itself may have been mended since)
                    "descent": release,
                },
            }  # fmt: skip
            for r in self.rows
            for s in self.seeds
            for k in range(r.restarts)
        ]


def restart_seed(seed: int, restart: int) -> int:
    """The training seed of a row seed's restart: the seed itself for restart 0, else a
    31-bit number of numpy's ``SeedSequence([seed, restart])`` (an independent stream, not
    another row seed's neighbour)."""
    if restart == 0:
        return seed
    return int(np.random.SeedSequence([seed, restart]).generate_state(1)[0] >> 1)


# ---------------------------------------------------------------------- the file
def row_names(text: str) -> list[str]:
    """The row names of ``--rows NAME,NAME…``; a ``ValueError`` for none."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ValueError("--rows: give at least one row name")
    return names


def load_sweep(path: str | Path) -> Sweep:
    """The sweep in ``path`` (TOML), every field checked: a ``ValueError`` that names the
    file, the field and the value."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{path}: no such sweep file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: not a TOML file ({e})") from None
    where = str(path)
    check_known_fields(raw, _SWEEP_KEYS, where)
    suite = raw.get("suite", DEFAULT_SUITE)
    try:
        all_tasks = tasks(suite)
    except ValueError as e:
        raise ValueError(f"{where}: suite: {e}") from None
    split = raw.get("split", TEST)
    if split not in SPLITS:
        raise ValueError(f"{where}: split {split!r}: choose from {', '.join(SPLITS)}")
    in_split = [t.name for t in all_tasks if t.split == split and t.has_optimum]
    chosen = raw.get("tasks", in_split)
    if not (isinstance(chosen, list) and chosen and all(isinstance(t, str) for t in chosen)):
        raise ValueError(f"{where}: tasks must be a non-empty list of task names, got {chosen!r}")
    for t in chosen:
        if t not in in_split:
            raise ValueError(
                f"{where}: tasks: {t!r} is not a scored task of {suite} {split} ({', '.join(in_split)})"
            )
    seeds = raw.get("seeds")
    if not (isinstance(seeds, list) and seeds):
        raise ValueError(f"{where}: seeds must be a non-empty list of integers, got {seeds!r}")
    for s in seeds:
        check_number(f"{where}: seeds", s, 0, 2**31 - 1, integer=True)
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"{where}: seeds repeat: {seeds}")
    episodes = raw.get("episodes", 1)
    check_number(f"{where}: episodes", episodes, 1, 10_000, integer=True)
    defaults = {k: raw[k] for k in _EVAL_KEYS if k in raw}
    rows = raw.get("rows")
    if not (isinstance(rows, dict) and rows):
        raise ValueError(f"{where}: rows: give at least one [rows.NAME] table")
    train_roads = {t.road for t in all_tasks if t.split == TRAIN}
    return Sweep(
        source=where,
        rows=tuple(
            _row(name, {**defaults, **spec}, f"{where}: rows.{name}", train_roads, suite)
            for name, spec in rows.items()
        ),  # fmt: skip
        seeds=tuple(int(s) for s in seeds),
        suite=suite,
        split=split,
        episodes=int(episodes),
        tasks=tuple(chosen),
    )


def _row(name: str, spec: Any, where: str, train_roads: set[str], suite: str) -> Row:
    from descent_env.env import EnvConfig

    if not _NAME.match(name):
        raise ValueError(f"{where}: a row's name is a folder name (letters, digits, _ . -), got {name!r}")
    if not isinstance(spec, dict):
        raise ValueError(f"{where}: must be a table, got {spec!r}")
    check_known_fields(spec, _ROW_KEYS, where)
    algo = spec.get("algo")
    if algo not in ALGOS:
        raise ValueError(f"{where}.algo: {algo!r} is none of {', '.join(sorted(ALGOS))}")
    road = spec.get("road")
    if road not in train_roads:
        raise ValueError(
            f"{where}.road: {road!r} is not a train task of {suite} "
            f"(train on {', '.join(sorted(train_roads))})"
        )
    timesteps = spec.get("timesteps")
    check_number(f"{where}.timesteps", timesteps, 1, 1e10, integer=True)
    n_envs = spec.get("n_envs")
    check_number(f"{where}.n_envs", n_envs, 1, 4096, integer=True, optional=True)
    env = spec.get("env", {})
    if not isinstance(env, dict):
        raise ValueError(f"{where}.env: must be a table of EnvConfig fields, got {env!r}")
    fields = {f.name for f in dataclasses.fields(EnvConfig)} - _TASK_FIELDS
    check_known_fields(env, fields, f"{where}.env")
    for pooled in env.get("road_pool", []) if isinstance(env.get("road_pool", []), list) else []:
        if pooled not in train_roads - {"procedural"}:
            raise ValueError(f"{where}.env.road_pool: {pooled!r} is not a train road of {suite}")
    try:
        EnvConfig(**train_env(road, env)[1])
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}.env: {e}") from None
    sb3 = spec.get("sb3", {})
    if not isinstance(sb3, dict):
        raise ValueError(f"{where}.sb3: must be a table of {algo} arguments, got {sb3!r}")
    check_sb3_kwargs(algo, algo_defaults(algo)["kwargs"] | sb3, f"{where}.sb3")  # as train merges them
    check_sb3_with_env(sb3, env, f"{where}.sb3")
    eval_road = spec.get("eval_road", "l218-like")
    if eval_road not in train_roads:
        raise ValueError(f"{where}.eval_road: {eval_road!r} is not a train task of {suite}")
    eval_steps = spec.get("eval_steps", 50_000)
    check_number(f"{where}.eval_steps", eval_steps, 1, 1e9, integer=True)
    eval_episodes = spec.get("eval_episodes", 1)
    check_number(f"{where}.eval_episodes", eval_episodes, 1, 1000, integer=True)
    model = spec.get("model", "best")
    if model not in MODELS:
        raise ValueError(f"{where}.model: {model!r}: choose from {', '.join(MODELS)}")
    if model == "selected" and road != "procedural":
        raise ValueError(f"{where}.model: 'selected' chooses on held-out procedural roads of the run's "
                         f"training distribution; the row trains on {road!r}")  # fmt: skip
    restarts = spec.get("restarts", 1)
    check_number(f"{where}.restarts", restarts, 1, MAX_RESTARTS, integer=True)
    if restarts > 1 and model != "best":
        raise ValueError(f"{where}.restarts: a seed's restarts are chosen on their EvalCallback's best "
                         f"evaluation, the 'best' model's; the row scores model = {model!r}")  # fmt: skip
    if restarts > 1 and eval_steps > timesteps:
        raise ValueError(f"{where}.restarts: a seed's restarts are chosen on their evaluations, and "
                         f"eval_steps {eval_steps} > timesteps {timesteps} evaluates none")  # fmt: skip
    if model == "final" and sb3.get("eval_target_actor") is True:
        raise ValueError(f"{where}.sb3.eval_target_actor: chooses the best model, and model = 'final' "
                         "scores the final actor: the option would change nothing")  # fmt: skip
    return Row(name, algo, road, int(timesteps), tuple(env.items()), tuple(sb3.items()),
               None if n_envs is None else int(n_envs), eval_road, int(eval_steps), int(eval_episodes),
               model, int(restarts))  # fmt: skip


def train_env(road: str, env: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """The road and env keyword arguments of :func:`baselines.train.train` for a run on the
    train task ``road`` with the EnvConfig fields ``env`` (the procedural task: random roads,
    the env named after the bundled road it falls back on)."""
    base = {"procedural": True} if road == "procedural" else {}
    return ("l218-like" if road == "procedural" else road), base | {
        k: tuple(v) if isinstance(v, list) else v for k, v in env.items()
    }


# ---------------------------------------------------------------------- one run
def sweep_job(job: dict[str, Any]) -> dict[str, Any]:
    """Train one run (unless its folder holds one trained with the same settings) and score
    it on the sweep's tasks; the record is written to the run's ``sweep_run.json`` and
    returned. A run that fails returns its error (the others go on)."""
    folder = Path(job["folder"])
    training, scoring = job["training"], job["scoring"]
    place = {"seed": job["seed"], "restart": job["restart"]}
    t0 = time.perf_counter()
    try:
        import torch

        torch.set_num_threads(max(1, int(job.get("threads", 1))))
        old = _previous(folder)
        if old is None or _trained_otherwise(old, training):
            _train(training, folder)
            trained_as = {"trained_as": _digest(_as_trained(training))}
        elif old.get("scoring") == scoring and Path(str(old.get("folder"))).resolve() == folder.resolve():
            return old | place | {"eval_best": eval_best(folder)}
        else:  # rescored (a record of another scoring, or of the folder it was copied from): it was
            # trained as its old record says (a record older than the field: none)
            trained_as = {k: old[k] for k in ("trained_as",) if k in old}
        meta = json.loads((folder / "meta.json").read_text())
        record = {"row": job["row"], **place, "folder": str(folder), "training": training, **trained_as,
                  "scoring": scoring, **score_run(folder, training["suite"], scoring),
                  "eval_best": eval_best(folder), "train_wall_s": meta.get("train_wall_s"),
                  "steps": meta["timesteps"]}  # fmt: skip
    except Exception as e:  # noqa: BLE001 - one failed run is reported, the sweep goes on
        return {"row": job["row"], **place, "folder": str(folder), "training": training, "scoring": scoring,
                "error": f"{type(e).__name__}: {e}"}  # fmt: skip
    record["wall_s"] = round(time.perf_counter() - t0, 1)
    write_atomic(folder / RUN_RECORD, json.dumps(record, indent=2))
    again = f" restart {place['restart']} (seed {training['seed']})" if place["restart"] else ""
    print(f"sweep: {job['row']} seed {place['seed']}{again}: mean score {record['mean_score']:.3f}, "
          f"finished {record['finish_rate']:.0%}", file=sys.stderr, flush=True)  # fmt: skip
    return record


def eval_best(folder: Path) -> float | None:
    """The best mean return of a run's EvalCallback evaluations (``eval/evaluations.npz``,
    the one its best model was saved at); None where it evaluated none."""
    path = folder / "eval" / "evaluations.npz"
    if not path.is_file():
        return None
    with np.load(path, allow_pickle=False) as e:
        results = np.asarray(e["results"], dtype=float)
    means = results.mean(axis=1)
    means = means[np.isfinite(means)]  # (a NaN would win every comparison of the ranking)
    return float(means.max()) if means.size else None


def _as_trained(training: dict[str, Any]) -> dict[str, Any]:
    """A run's training record with what ``train`` fills in where the row is silent (the
    SB3 arguments of :func:`baselines.sb3_args.with_defaults`, the algorithm's ``n_envs``,
    EnvConfig's fields), so that a row writing one of those defaults out is the same run as
    one that leaves it out. The defaults are this release's: a run trained under other ones
    (``hyperparams.VERSION``) is refused when it is loaded, not here."""
    from descent_env.env import EnvConfig

    spec = ALGOS.get(str(training.get("algo"))) if isinstance(training, dict) else None
    if spec is None:  # (no such record is written; compared as it is)
        return training
    env = {f.name: f.default for f in dataclasses.fields(EnvConfig) if f.name not in _TASK_FIELDS}
    env = json.loads(json.dumps({k: v for k, v in env.items() if v is not dataclasses.MISSING}))
    return training | {
        "sb3": with_defaults(training["algo"], training.get("sb3") or {}),
        "env": env | (training.get("env") or {}),
        "n_envs": training.get("n_envs") or spec["n_envs"],
    }


#: EnvConfig fields added since runs were first recorded whose default rides as before (a
#: forward scale of None is ``ax_scale_mps2``'s): a run recorded before one existed, its
#: digest taken without it, is the same run while the field keeps that default
NEUTRAL_ADDITIONS = {"ax_forward_scale_mps2": None}


def _digests(as_trained: dict[str, Any]) -> set[str]:
    """:func:`_digest` of a training as trained, and of it without the
    :data:`NEUTRAL_ADDITIONS` at their defaults (as a record of before them has it)."""
    env = as_trained.get("env")
    if not isinstance(env, dict):
        return {_digest(as_trained)}
    before = {k: v for k, v in env.items() if k not in NEUTRAL_ADDITIONS or v != NEUTRAL_ADDITIONS[k]}
    return {_digest(as_trained), _digest(as_trained | {"env": before})}


def _digest(as_trained: dict[str, Any]) -> str:
    """A record's ``trained_as``: a digest of a training as trained (:func:`_as_trained`,
    with this release's defaults filled in), so a default that changes after the run was
    trained (an EnvConfig field's, say) changes it."""
    return hashlib.sha256(json.dumps(as_trained, sort_keys=True).encode()).hexdigest()[:16]


def _trained_otherwise(old: dict[str, Any], training: dict[str, Any]) -> list[str]:
    """What the run of the record ``old`` was trained with otherwise than ``training`` asks:
    the settings that differ, or the defaults where only those did (its ``trained_as``
    against today's); empty for the same run."""
    was, now = _as_trained(old["training"]), _as_trained(training)
    changed = sorted(k for k in set(was) | set(now) if was.get(k) != now.get(k))
    if not changed and "trained_as" in old and old["trained_as"] not in _digests(now):
        changed = ["defaults (an EnvConfig or SB3 default has changed since it was trained)"]
    return changed


def _previous(folder: Path) -> dict[str, Any] | None:
    path = folder / RUN_RECORD
    if not path.is_file() or not (folder / "meta.json").is_file():
        return None
    try:
        old = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        return None
    return old if isinstance(old, dict) and "training" in old else None  # (failed runs write no record)


def _train(training: dict[str, Any], folder: Path) -> None:
    from baselines.train import train

    road, env_kwargs = train_env(training["road"], training["env"])
    train(
        road,
        training["algo"],
        training["timesteps"],
        training["seed"],
        folder,
        env_kwargs=env_kwargs,
        eval_road=training["eval_road"],
        eval_freq_steps=training["eval_steps"],
        eval_episodes=training["eval_episodes"],
        n_envs=training["n_envs"],
        progress_bar=False,
        overrides=training["sb3"],
        checkpoint_freq_steps=max(training["timesteps"] // 10, 1),
    )


def score_run(folder: Path, suite: str, scoring: dict[str, Any]) -> dict[str, Any]:
    """A run's model (``scoring["model"]``: the EvalCallback's ``best``, the ``final`` one,
    or the one ``descent select`` keeps on :data:`SELECT_ROADS` held-out procedural roads,
    chosen here) ridden on ``scoring["tasks"]``, each scored against its stored optimum."""
    from baselines.executor import LocalExecutor
    from baselines.select import procedural_task, select_checkpoint
    from descent_env.bench.evaluate import run_task
    from descent_env.bench.optima import stored_optima

    best = folder / "best" / "best_model.zip"
    policy = best if scoring["model"] == "best" and best.is_file() else folder / "model.zip"
    if scoring["model"] == "selected":  # in this worker, one ride after another
        select_checkpoint(folder, [procedural_task(folder, SELECT_ROADS)], LocalExecutor(1))
        policy = folder / "selected" / "model.zip"
    records = stored_optima(suite)
    rows = [run_task(str(policy), suite, t, scoring["episodes"], records.get(t)) for t in scoring["tasks"]]
    scores = [r["score"] for r in rows]
    return {"policy": str(policy), "tasks": rows, "mean_score": float(np.mean(scores)),
            "finish_rate": float(np.mean([r["finish_rate"] for r in rows]))}  # fmt: skip


# ---------------------------------------------------------------------- the sweep
def check_folders(sweep: Sweep, out: Path) -> None:
    """Refuse, before anything runs, a run folder that holds a run trained otherwise."""
    for job in sweep.jobs(out):
        old = _previous(Path(job["folder"]))
        if old is not None and (changed := _trained_otherwise(old, job["training"])):
            raise ValueError(
                f"{job['folder']}: holds a run trained with other {', '.join(changed)}; "
                "remove it or give another --out (nothing is replaced)"
            )


def cpu_threads() -> int:
    """The threads this process computes on: ``OMP_NUM_THREADS`` where it starts with a
    positive whole number (its first level: "4,2" is 4), as torch's own default, else the
    cores. Two test workers on two cores set it to 1: a sweep in one of them that took both
    cores' threads slowed a training beside it 24-fold (torch's OpenMP threads, four on two
    cores, wait by spinning)."""
    first = os.environ.get("OMP_NUM_THREADS", "").split(",")[0].strip()
    return int(first) if first.isascii() and first.isdecimal() and int(first) > 0 else os.cpu_count() or 1


def run_sweep(sweep: Sweep, out: str | Path, executor=None, threads: int | None = None) -> dict[str, Any]:
    """Every run of ``sweep`` through ``executor`` (default: local processes, one per core),
    then the table; returns what ``OUT/sweep.json`` holds."""
    from baselines.executor import LocalExecutor

    out = Path(out)
    check_folders(sweep, out)
    jobs = sweep.jobs(out)
    executor = executor or LocalExecutor(min(os.cpu_count() or 1, len(jobs)))
    processes = getattr(executor, "processes", None)  # (a Ray task gets one CPU)
    threads = threads or (max(1, cpu_threads() // processes) if processes else 1)
    out.mkdir(parents=True, exist_ok=True)
    records = executor.map(sweep_job, [job | {"threads": threads} for job in jobs])
    result = summarise(sweep, records)
    write_tables(result, out)
    return result


def kept_runs(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Of a row's finished runs, each seed's one: the restart whose EvalCallback evaluated
    best (the lowest restart of a tie, or where none evaluated), in the seeds' order."""
    by_seed: dict[int, list[dict[str, Any]]] = {}
    for r in runs:
        by_seed.setdefault(r["seed"], []).append(r)

    def rank(r: dict[str, Any]) -> tuple[float, int]:
        best = r.get("eval_best")
        return (-math.inf if best is None else best, -r["restart"])

    return [max(seed_runs, key=rank) for seed_runs in by_seed.values()]


def summarise(sweep: Sweep, records: list[dict[str, Any]]) -> dict[str, Any]:
    """Per row: IQM and mean score with 95 % stratified bootstrap intervals over its seeds ×
    tasks (each seed's kept restart, :func:`kept_runs`), the finish rate, each task's finish
    rate and its finished seeds' median, smallest and largest gap, steps and wall time (a
    seed's: the sum of its restarts')."""
    from baselines.stats import summary

    rows, kept = [], set()  # (row, seed, restart) of each seed's kept run
    for row in sweep.rows:
        mine = [r for r in records if r["row"] == row.name]
        done = [r for r in mine if "error" not in r]
        ok = kept_runs(done)
        kept |= {(r["row"], r["seed"], r["restart"]) for r in ok}
        entry: dict[str, Any] = {"row": row.name, "algo": row.algo, "road": row.road,
                                 "timesteps": row.timesteps, "restarts": row.restarts, "seeds": len(ok),
                                 "failed": sum("error" in r for r in mine)}  # fmt: skip
        if ok:
            scores = np.array([[t["score"] for t in r["tasks"]] for r in ok])
            wall_by_seed: dict[int, float] = {}
            for r in done:
                if r.get("train_wall_s") is not None:
                    wall_by_seed[r["seed"]] = wall_by_seed.get(r["seed"], 0.0) + r["train_wall_s"]
            walls = list(wall_by_seed.values())
            per_task = {}
            for k, name in enumerate(sweep.tasks):
                gaps = [r["tasks"][k]["gap_pct"] for r in ok if r["tasks"][k]["gap_pct"] is not None]
                per_task[name] = {"finish_rate": float(np.mean([r["tasks"][k]["finish_rate"] for r in ok])),
                                  "gap_pct_median": float(np.median(gaps)) if gaps else None,
                                  "gap_pct_min": min(gaps, default=None),
                                  "gap_pct_max": max(gaps, default=None)}  # fmt: skip
            entry |= summary(scores) | {
                "finish_rate": float(np.mean([r["finish_rate"] for r in ok])),
                "train_wall_s_median": float(np.median(walls)) if walls else None,
                "per_task": per_task,
            }
        rows.append(entry)
    runs = [r | {"kept": (r["row"], r["seed"], r["restart"]) in kept} for r in records]
    return {"sweep": sweep.source, "suite": sweep.suite, "split": sweep.split, "tasks": list(sweep.tasks),
            "episodes": sweep.episodes, "rows": rows, "runs": runs}  # fmt: skip


def markdown(result: dict[str, Any]) -> str:
    head = ("| row | algorithm | trained on | steps | seeds | IQM score [95 % CI] | mean score [95 % CI] "
            "| finished | train wall per seed |\n")  # fmt: skip
    lines = [head, "|---|---|---|---|---|---|---|---|---|\n"]
    for r in result["rows"]:
        if not r["seeds"]:
            lines.append(f"| {r['row']} | {r['algo']} | {r['road']} | {r['timesteps']:,} "
                         f"| 0 ({r['failed']} failed runs) | — | — | — | — |\n")  # fmt: skip
            continue
        restarts = r["restarts"]
        wall = "—" if r["train_wall_s_median"] is None else f"{r['train_wall_s_median'] / 60:.1f} min"
        wall += f" ({restarts} runs)" if restarts > 1 and r["train_wall_s_median"] is not None else ""
        failed = f" ({r['failed']} failed run{'s' * (r['failed'] != 1)})" if r["failed"] else ""
        best_of = f", each the best of {restarts} runs" if restarts > 1 else ""
        lines.append(
            f"| {r['row']} | {r['algo']} | {r['road']} | {r['timesteps']:,} | {r['seeds']}{best_of}{failed} "
            f"| {r['iqm']:.3f} [{r['iqm_lo']:.3f}, {r['iqm_hi']:.3f}] "
            f"| {r['mean']:.3f} [{r['mean_lo']:.3f}, {r['mean_hi']:.3f}] "
            f"| {r['finish_rate']:.0%} | {wall} |\n"
        )
    names = result["tasks"]
    lines += ["\n", "| row | " + " | ".join(names) + " |\n", "|---|" + "---|" * len(names) + "\n"]
    for r in result["rows"]:
        if not r["seeds"]:
            continue
        cells = []
        for n in names:
            t = r["per_task"][n]
            gap = "" if t["gap_pct_median"] is None else f", {t['gap_pct_median']:+.1f} %"
            if t["gap_pct_min"] != t["gap_pct_max"]:  # two seeds or more finished, not alike
                gap += f" ({t['gap_pct_min']:+.1f} … {t['gap_pct_max']:+.1f})"
            cells.append(f"{t['finish_rate']:.0%}{gap}")
        lines.append(f"| {r['row']} | " + " | ".join(cells) + " |\n")
    lines.append(
        "\nScores T_opt / T per task (0 for a crash); IQM and mean over seeds × tasks with 95 % "
        "stratified bootstrap intervals; per task: the share of seeds that finished, the median gap of "
        "those (their fastest … slowest in brackets). A seed of a row of restarts is its run whose "
        "evaluations during training were best; its wall time is its runs' sum.\n"
    )
    return "".join(lines)


def runs_csv(result: dict[str, Any]) -> str:
    rows = []
    for r in result["runs"]:
        by = {t["task"]: t["score"] for t in r.get("tasks", [])}
        rows.append([r["row"], r["seed"], r["restart"], r["training"]["seed"],
                     int(r["kept"]), r["folder"], r.get("steps"), r.get("train_wall_s"),
                     r.get("eval_best"), r.get("mean_score"), r.get("finish_rate"), r.get("error", ""),
                     *(by.get(n) for n in result["tasks"])])  # fmt: skip
    return csv_text(["row", "seed", "restart", "run_seed", "kept", "folder", "steps", "train_wall_s",
                     "eval_best", "mean_score", "finish_rate", "error", *result["tasks"]], rows)  # fmt: skip


def write_tables(result: dict[str, Any], out: Path) -> list[Path]:
    paths = [write_atomic(out / "sweep.json", json.dumps(result, indent=2)),
             write_atomic(out / "runs.csv", runs_csv(result)),
             write_atomic(out / "summary.md", markdown(result))]  # fmt: skip
    curves = plot_curves(result, out / "learning_curves.png")
    return paths + ([curves] if curves else [])


def plot_curves(result: dict[str, Any], path: Path) -> Path | None:
    """Per row: the median over seeds (their kept restarts) of minus the held-out
    evaluation's return (the EvalCallback's, on the row's eval road) against env steps, the
    seeds' range shaded."""
    from descent_env.figures import pyplot, save_figure

    curves: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for r in result["runs"]:
        evals = Path(r["folder"]) / "eval" / "evaluations.npz"
        if "error" in r or not r["kept"] or not evals.is_file():
            continue
        with np.load(evals, allow_pickle=False) as e:
            curves.setdefault(r["row"], []).append((e["timesteps"], -e["results"].mean(axis=1)))
    if not curves:
        return None
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 5), constrained_layout=True)
    for k, (row, runs) in enumerate(curves.items()):
        n = min(len(s) for s, _ in runs)
        steps = runs[0][0][:n]
        y = np.array([v[:n] for _, v in runs])
        ax.plot(
            steps, np.median(y, axis=0), lw=1.6, color=f"C{k}", label=f"{row} (median of {len(runs)} seeds)"
        )
        ax.fill_between(steps, y.min(axis=0), y.max(axis=0), color=f"C{k}", alpha=0.2)
    ax.set_yscale("log")
    ax.set_xlabel("env steps")
    ax.set_ylabel("− held-out evaluation return [s] (crash penalties included)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return save_figure(fig, path)
