"""The benchmark's reference optima, computed by the OCP, and ``descent bench``:
``list`` the tasks, ``verify`` (re-solve every task and check the stored figures;
``--update`` stores them), ``evaluate POLICY`` (:func:`descent_env.bench.evaluate`)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from descent_env.bench.optima import mismatch, optima_file, stored_optima
from descent_env.bench.suite import DEFAULT_SUITE, SPLITS, SUITES, Task, tasks
from descent_env.cli.args import number, output_dir
from descent_env.env.config import EnvConfig
from descent_env.files import write_atomic

SPACING_M = 1.0  # the optima's grid: 0.1 % of the time from the 2 m grid's (docs/OCP.md)
VERIFY_RTOL = 1e-4


def task_options(task: Task):
    """The OCP of a task: its true road and rider from the env's start state (the map a
    GPS-noisy variant shows changes what the rider sees, not the road it rides)."""
    from ocp.min_time import OcpOptions

    cfg = EnvConfig(**{k: v for k, v in task.env_kwargs().items() if k != "procedural"})
    return OcpOptions(
        spacing_m=SPACING_M,
        v0_mps=cfg.v0_mps,
        n0_m=cfg.n0_m,
        chi0_rad=0.0,
        gg_margin_mps2=cfg.gg_margin_mps2,
        lateral_margin_m=cfg.lateral_margin_m,
    )


def solve_task(task: Task) -> dict[str, Any]:
    """The stored record of a task's optimum (raises when the OCP does not converge)."""
    from dataclasses import asdict

    from descent_env.cli import package_version
    from descent_env.road.bundled import load_road
    from ocp.min_time import solve_min_time

    options = task_options(task)
    t0 = time.perf_counter()
    sol = solve_min_time(load_road(task.road), task.true_rider, options)
    if not sol.converged:
        raise RuntimeError(f"task {task.name}: the OCP did not converge ({sol.status}); no optimum to store")
    return {
        "optimal_time_s": round(sol.time_s, 6),
        "hash": task.content_hash(),
        "fingerprint": task.fingerprint(),
        "road": task.road,
        "rider": task.true_rider.as_dict(),
        "solver": {k: v for k, v in asdict(options).items() if v is not None},
        "grid": {"nodes": sol.nodes, "spacing_m": SPACING_M},
        "max_usage": round(float(sol.usage.max()), 6),
        "iterations": sol.iterations,
        "wall_s": round(time.perf_counter() - t0, 1),
        "package_version": package_version(),
    }


def verify(suite: str, names: list[str] | None = None, update: bool = False, progress=print) -> list[dict]:
    """Re-solve the tasks (all with an optimum, or ``names``) and compare with the stored
    records: rows of task, stored, solved, relative difference, ok. With ``update`` the
    solved records replace the stored ones (the file rewritten atomically)."""
    stored = stored_optima(suite)
    chosen = [t for t in tasks(suite) if t.has_optimum and (not names or t.name in names)]
    unknown = set(names or ()) - {t.name for t in tasks(suite)}
    if unknown:
        raise ValueError(f"verify: {sorted(unknown)} not tasks of {suite}")
    without = sorted(set(names or ()) - {t.name for t in chosen})
    if without:
        raise ValueError(f"verify: {without} have no optimum to verify (a distribution of roads)")
    rows, solved, same = [], {}, {}
    for t in chosen:
        # a GPS-noisy map's task rides the same road with the same rider: the same OCP
        key = (t.road, json.dumps(t.true_rider.as_dict(), sort_keys=True), repr(task_options(t)))
        if key not in same:
            same[key] = solve_task(t)
        rec = solved[t.name] = {**same[key], "hash": t.content_hash(), "fingerprint": t.fingerprint()}
        old = stored.get(t.name)
        old_time = (old or {}).get("optimal_time_s")
        rel = None if not isinstance(old_time, int | float) else abs(rec["optimal_time_s"] / old_time - 1.0)
        hash_ok = old is not None and not mismatch(t, old)
        ok = bool(hash_ok and rel is not None and rel <= VERIFY_RTOL)
        row = {"task": t.name, "stored_s": old_time,
               "solved_s": rec["optimal_time_s"], "rel_diff": rel, "hash_ok": hash_ok, "ok": ok,
               "wall_s": rec["wall_s"]}  # fmt: skip
        rows.append(row)
        if progress:
            progress(row)
        if update:  # after every task: a later one that fails loses none of these
            merged = {**stored, **solved}
            order = [t.name for t in tasks(suite) if t.name in merged]
            data = {"suite": suite, "tasks": {k: merged[k] for k in order}}
            write_atomic(optima_file(suite), json.dumps(data, indent=1, ensure_ascii=False) + "\n")
    return rows


# ---------------------------------------------------------------------- the CLI
def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="the benchmark: its tasks, their optima, a policy's score")
    acts = p.add_subparsers(dest="bench_action", required=True, metavar="ACTION")
    suite_help = f"the suite ({', '.join(SUITES)})"
    ls = acts.add_parser("list", help="the tasks of a suite, with their stored optima and Gymnasium ids")
    ls.add_argument("--suite", default=DEFAULT_SUITE, choices=sorted(SUITES), help=suite_help)
    ls.add_argument("--json", action="store_true", help="print JSON")
    ls.set_defaults(func=_list)
    v = acts.add_parser("verify", help="re-solve every task's optimum and check the stored figures (1e-4)")
    v.add_argument("--suite", default=DEFAULT_SUITE, choices=sorted(SUITES), help=suite_help)
    v.add_argument(
        "--tasks", nargs="+", metavar="TASK", help="only these tasks (default: all with an optimum)"
    )
    v.add_argument("--update", action="store_true", help="store the solved optima (for a new suite version)")
    v.add_argument("--json", action="store_true", help="print JSON")
    v.set_defaults(func=_verify)
    e = acts.add_parser("evaluate", help="score a policy on a split: finish rate, time, gap, T_opt / T")
    e.add_argument(
        "policy",
        help="a controller (heuristic, line[:DELTA], ocp, ...), an SB3 run folder or zip (or sb3:RUN), "
        "module:function or path/to/file.py:function (a callable obs -> action)",
    )
    e.add_argument("--suite", default=DEFAULT_SUITE, choices=sorted(SUITES), help=suite_help)
    e.add_argument("--split", default="test", choices=SPLITS, help="which tasks")
    e.add_argument("--episodes", type=number(1, 10_000, integer=True), default=1, help="episodes per task")
    e.add_argument("--workers", type=number(1, 256, integer=True), default=1, help="local processes")
    e.add_argument("--ray", metavar="ADDRESS", help="run the tasks on Ray ('local' starts one here)")
    e.add_argument("--out", type=output_dir, help="write result.json/.csv/.md and scores.png here")
    e.add_argument("--json", action="store_true", help="print JSON")
    e.set_defaults(func=_evaluate)


def _list(args: argparse.Namespace) -> int:
    stored = stored_optima(args.suite)
    rows = [
        {"task": t.name, "split": t.split, "road": t.road,
         "optimal_time_s": (stored.get(t.name) or {}).get("optimal_time_s") if t.has_optimum else None,
         "gym_id": t.gym_id(args.suite), "description": t.description}
        for t in tasks(args.suite)
    ]  # fmt: skip
    if args.json:
        print(json.dumps({"suite": args.suite, "tasks": rows}, indent=2, ensure_ascii=False))
        return 0
    print(f"{args.suite}: {len(rows)} tasks")
    for r in rows:
        opt = "—" if r["optimal_time_s"] is None else f"{r['optimal_time_s']:.2f} s"
        print(f"  {r['split']:<5} {r['task']:<22} {opt:>11}  {r['gym_id']:<36} {r['description']}")
    return 0


def _verify(args: argparse.Namespace) -> int:
    def show(row: dict) -> None:
        if not args.json:
            rel = "—" if row["rel_diff"] is None else f"{row['rel_diff']:.1e}"
            mark = "ok" if row["ok"] else ("stored" if args.update else "MISMATCH")
            print(f"  {row['task']:<22} stored {row['stored_s']}  solved {row['solved_s']:.6f}  "
                  f"rel {rel}  hash {'ok' if row['hash_ok'] else 'differs'}  {mark}  ({row['wall_s']} s)",
                  flush=True)  # fmt: skip

    rows = verify(args.suite, args.tasks, args.update, show)
    if args.json:
        print(json.dumps({"suite": args.suite, "tasks": rows}, indent=2))
    bad = [r["task"] for r in rows if not r["ok"]]
    if bad and not args.update:
        print(f"descent bench verify: {len(bad)} task(s) differ from the stored optima: {', '.join(bad)}",
              file=sys.stderr)  # fmt: skip
        return 1
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from descent_env.bench.evaluate import evaluate, markdown, write_report

    def show(row: dict) -> None:
        if not args.json:
            gap = "—" if row["gap_pct"] is None else f"{row['gap_pct']:+.2f} %"
            print(
                f"  {row['task']:<22} finished {row['finish_rate']:.0%}  gap {gap}",
                file=sys.stderr,
                flush=True,
            )

    result = evaluate(args.policy, args.suite, args.split, args.episodes, args.workers, args.ray, show)
    if args.out:
        write_report(result, args.out)
    print(json.dumps(result, indent=2) if args.json else markdown(result))
    return 0
