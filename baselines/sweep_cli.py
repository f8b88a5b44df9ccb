"""``descent sweep | tune``: seeds × algorithms × settings from one file, on local processes
or Ray; Optuna searches of SB3 hyperparameters on the benchmark's train split."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from descent_env.cli.args import input_file, json_table, number, output_dir


def register(sub: argparse._SubParsersAction) -> None:
    from baselines.tune import SAMPLERS

    s = sub.add_parser(
        "sweep",
        help="train seeds × rows from a TOML file, score each run on a benchmark split, one table",
        description="Train every row × seed of FILE (baselines/sweep.py documents the file) on the "
        "benchmark's train split, score each run on the split the file names, and write "
        "OUT/sweep.json, runs.csv, summary.md (IQM and bootstrap intervals) and learning_curves.png. "
        "Runs already trained with the same settings are reused.",
    )
    s.add_argument("file", metavar="FILE", type=input_file, help="the sweep (TOML)")
    s.add_argument("--out", required=True, metavar="DIR", type=output_dir, help="runs and tables")
    s.add_argument("--ray", metavar="ADDRESS", help="one Ray task per run ('auto', 'local' or host:port)")
    s.add_argument(
        "--processes", type=number(1, 256, integer=True), help="local runs at once (default: the CPU count)"
    )
    s.add_argument(
        "--threads",
        type=number(1, 256, integer=True),
        help="torch threads per run (default: OMP_NUM_THREADS, else the cores, / processes)",
    )
    s.add_argument(
        "--rows",
        metavar="NAME[,NAME…]",
        help="train and score these rows of FILE alone (the tables hold them alone)",
    )
    s.add_argument("--dry-run", action="store_true", help="list the runs and stop")
    s.add_argument("--json", action="store_true", help="print OUT/sweep.json's rows")
    s.set_defaults(func=_sweep)

    t = sub.add_parser(
        "tune",
        help="Optuna search of an algorithm's hyperparameters on a train task (TPE, median pruning)",
    )
    t.add_argument("algo", choices=sorted(SAMPLERS), help="the algorithm")
    t.add_argument(
        "--out", required=True, metavar="DIR", type=output_dir, help="study.db, trials/, best.json"
    )
    t.add_argument("--road", default="l218-like", help="the train task trained on (l218-like or procedural)")
    t.add_argument("--eval-road", default="l218-like", help="the train task of the held-out evaluations")
    t.add_argument(
        "--eval-episodes",
        type=number(1, 1_000, integer=True),
        default=1,
        help="episodes an evaluation (on procedural: that many fresh roads, the same at every evaluation)",
    )
    t.add_argument("--trials", type=number(1, 100_000, integer=True), default=20, help="trials to run")
    t.add_argument("--timeout-s", type=number(1, 1e7), help="stop starting trials after this wall time")
    t.add_argument(
        "--timesteps", type=number(1, 1e10, integer=True), default=200_000, help="env steps a trial"
    )
    t.add_argument(
        "--eval-steps",
        type=number(1, 1e9, integer=True),
        default=20_000,
        help="env steps between evaluations",
    )
    t.add_argument("--n-envs", type=number(1, 4096, integer=True), help="parallel riders")
    t.add_argument(
        "--seed", type=number(0, 2**31 - 1, integer=True), default=0, help="sampler and training seed"
    )
    t.add_argument(
        "--startup-trials",
        type=number(0, 10_000, integer=True),
        default=5,
        help="random trials before TPE, and trials before any pruning",
    )
    t.add_argument(
        "--env", action="append", default=[], metavar="FIELD=VALUE", help="an EnvConfig field (JSON value)"
    )
    t.add_argument(
        "--sb3",
        action="append",
        default=[],
        metavar="KWARG=VALUE",
        help="an SB3 argument every trial trains with, not searched (as descent train's --sb3; "
        "e.g. 'policy_kwargs={\"n_critics\": 6}'); repeatable",
    )
    t.add_argument(
        "--enqueue",
        metavar="JSON",
        type=json_table,
        help="a point of the search tried as the study's next trial unless one holds it (the reference: "
        "e.g. the defaults), its parameters as trials.csv's params column names them",
    )
    t.add_argument(
        "--threads", type=number(1, 256, integer=True), help="torch threads (default: torch's, the cores)"
    )
    t.add_argument(
        "--seeds",
        type=number(1, 100, integer=True),
        default=1,
        help="training seeds a trial (SEED, SEED+1, …), scored by the mean of their bests",
    )
    t.add_argument("--json", action="store_true", help="print best.json")
    t.set_defaults(func=_tune)


def _sweep(args: argparse.Namespace) -> int:
    from baselines.executor import make_executor
    from baselines.sweep import check_folders, load_sweep, row_names, run_sweep

    sweep = load_sweep(args.file)
    if args.rows is not None:
        sweep = sweep.only(row_names(args.rows))
    out = Path(args.out)
    if args.dry_run:
        check_folders(sweep, out)
        jobs = sweep.jobs(out)
        for job in jobs:
            tr = job["training"]
            again = f" (restart {job['restart']} of seed {job['seed']})" if job["restart"] else ""
            print(
                f"{job['folder']}: {tr['algo']} on {tr['road']}, {tr['timesteps']:,} steps, "
                f"seed {tr['seed']}{again}"
            )
        k = len(sweep.tasks)
        print(f"{len(jobs)} runs, scored on {k} {sweep.split} task{'s' * (k != 1)}")
        return 0
    processes = args.processes
    executor = make_executor(args.ray, processes) if args.ray or processes else None
    result = run_sweep(sweep, out, executor, threads=args.threads)
    if args.json:
        print(json.dumps(result["rows"], indent=2))
    else:
        print((out / "summary.md").read_text(), end="")
        print(f"tables and curves: {out}")
    failed = [r for r in result["runs"] if "error" in r]
    for r in failed:
        print(f"descent: run {r['folder']} failed: {r['error']}")
    return 1 if failed else 0


def _tune(args: argparse.Namespace) -> int:
    from baselines.cli import _assignments
    from baselines.tune import tune
    from descent_env.env import EnvConfig

    fields = {f.name for f in dataclasses.fields(EnvConfig)} - {"road", "rider"}
    env_kwargs = _assignments(args.env, "--env", fields)
    try:
        EnvConfig(**env_kwargs)
    except (TypeError, ValueError) as e:
        raise ValueError(f"--env: {e}") from None
    result = tune(args.algo, args.out, road=args.road, trials=args.trials, timeout_s=args.timeout_s,
                  timesteps=args.timesteps, eval_steps=args.eval_steps, eval_road=args.eval_road,
                  eval_episodes=args.eval_episodes, env_kwargs=env_kwargs, n_envs=args.n_envs, seed=args.seed,
                  startup_trials=args.startup_trials, threads=args.threads, seeds=args.seeds,
                  fixed=_assignments(args.sb3, "--sb3", None), enqueue=args.enqueue)  # fmt: skip
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"{result['trials']} trials: {result['complete']} complete, {result['pruned']} pruned, "
              f"{result['failed']} failed")  # fmt: skip
        if "value" in result:
            print(f"best: trial {result['best_trial']}, return {result['value']:.2f}; SB3 arguments in "
                  f"{Path(args.out) / 'best.json'}")  # fmt: skip
    return 0 if "value" in result else 1
