"""The leaderboard of docs/BENCHMARK.md: every baseline on a split of the benchmark, through
the one evaluation entry (``descent_env.bench.evaluate``), as one Markdown table.

    python benchmarks/bench_leaderboard.py --out docs/leaderboard [--policies P ...] [--reuse]
        [--sweep sweeps/descent-v1.toml --runs runs/sweep-v1]

Each policy's full report (result.json/.csv/.md, scores.png) goes to OUT/<policy>/, the
table to OUT/leaderboard.md and stdout. ``--sweep`` adds the learned rows: the sweep is run
(``descent sweep``: its runs already in RUNS are reused, not trained again) and each of its
rows goes on the board over its seeds (mean score over seeds × tasks, its IQM with the 95 %
interval; a cell: the seeds that finished and their median gap); its tables go to
OUT/sweep/.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path

from descent_env.bench.evaluate import evaluate, write_report
from descent_env.bench.suite import DEFAULT_SUITE, tasks
from descent_env.files import write_atomic

DEFAULT_POLICIES = ("heuristic", "line", "line:0.5", "ocp", "mpc")


def table(results: list[dict]) -> str:
    names = [t.name for t in tasks(results[0]["suite"], results[0]["split"])]
    head = ["policy", "mean score", "finished", *names]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in results:
        by = {row["task"]: row for row in r["tasks"]}
        cells = []
        for n in names:
            row = by[n]
            if row["finish_rate"] < 1:
                cells.append(f"✗ {row['finish_rate']:.0%}")
            else:
                cells.append("—" if row["gap_pct"] is None else f"{row['gap_pct']:+.1f} %")
        score = "—" if r["mean_score"] is None else f"{r['mean_score']:.3f}"
        lines.append(f"| {r['policy']} | {score} | {r['finish_rate']:.0%} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def sweep_table(result: dict) -> str:
    """The sweep's rows in :func:`table`'s columns (without its header)."""
    lines = []
    for r in result["rows"]:
        if not r["seeds"]:
            continue
        cells = []
        for n in result["tasks"]:
            t = r["per_task"][n]
            k = round(t["finish_rate"] * r["seeds"])
            cells.append(
                f"{k}/{r['seeds']}"
                + ("" if t["gap_pct_median"] is None else f", {t['gap_pct_median']:+.1f} %")
            )
        label = (f"{r['row']} ({r['algo']}, {r['timesteps'] / 1e6:g} M steps, {r['seeds']} seeds; "
                 f"IQM {r['iqm']:.3f} [{r['iqm_lo']:.3f}, {r['iqm_hi']:.3f}])")  # fmt: skip
        lines.append(f"| {label} | {r['mean']:.3f} | {r['finish_rate']:.0%} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policies", nargs="+", default=list(DEFAULT_POLICIES))
    p.add_argument("--suite", default=DEFAULT_SUITE)
    p.add_argument("--split", default="test")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path("docs/leaderboard"))
    p.add_argument(
        "--reuse", action="store_true", help="take a policy's OUT/<policy>/result.json when it is there"
    )
    p.add_argument("--sweep", type=Path, help="a sweep file whose rows go on the board (descent sweep)")
    p.add_argument("--runs", type=Path, default=Path("runs/sweep-v1"), help="the sweep's run folders")
    args = p.parse_args(argv)
    results = []
    for policy in args.policies:
        done = args.out / re.sub(r"[^A-Za-z0-9_.-]+", "_", policy) / "result.json"
        if args.reuse and done.is_file():
            results.append(json.loads(done.read_text()))
            continue
        t0 = time.perf_counter()
        result = evaluate(policy, args.suite, args.split, workers=args.workers)
        result["wall_s"] = round(time.perf_counter() - t0, 1)
        write_report(result, args.out / re.sub(r"[^A-Za-z0-9_.-]+", "_", policy))
        print(
            f"{policy}: mean score {result['mean_score']}, {result['wall_s']} s", file=sys.stderr, flush=True
        )
        results.append(result)
    text = table(results)
    if args.sweep:
        from baselines.sweep import load_sweep, run_sweep, write_tables

        sweep = load_sweep(args.sweep)
        if (sweep.suite, sweep.split, list(sweep.tasks)) != (
            args.suite,
            args.split,
            [t.name for t in tasks(args.suite, args.split)],
        ):
            p.error(f"{args.sweep}: its runs are scored on other tasks than {args.suite} {args.split}")
        result = run_sweep(sweep, args.runs)
        write_tables(result, args.out / "sweep")
        text += sweep_table(result)
    write_atomic(args.out / "leaderboard.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
