"""Which model of a run to score: the checkpoint its EvalCallback chose on the train road
(``model = "best"``, the sweep's default) or the final one. Each run of a finished sweep
is scored again with its final model on the same tasks; the two are compared per row
(mean score, IQM with 95 % intervals, tasks finished), paired by seed.

    python benchmarks/bench_checkpoint_choice.py sweeps/descent-v1.toml --runs runs/sweep-v1 \
        --out docs/leaderboard/sweep/checkpoint_choice.json
    python benchmarks/bench_checkpoint_choice.py sweeps/offpolicy-l218.toml --runs runs/sweep-offpolicy-l218 \
        --rows td3-tuned-200k,td3-tuned-200k-tau005,td3-tuned-g099 \
        --out docs/leaderboard/offpolicy-l218-td3/checkpoint_choice.json
    python benchmarks/bench_checkpoint_choice.py sweeps/offpolicy-l218.toml --runs runs/sweep-offpolicy-l218 \
        --rows sac-tuned-300k --out docs/leaderboard/offpolicy-l218-sac300k/checkpoint_choice.json
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path

import numpy as np

from baselines.executor import LocalExecutor
from baselines.stats import summary
from baselines.sweep import RUN_RECORD, load_sweep, row_names, score_run
from descent_env.files import write_atomic


def final_scores(job: dict) -> list[float]:
    scoring = {"model": "final", "tasks": job["tasks"], "episodes": job["episodes"]}
    return [t["score"] for t in score_run(Path(job["folder"]), job["suite"], scoring)["tasks"]]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("sweep", type=Path)
    p.add_argument("--runs", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--rows", help="some rows of the sweep alone (NAME,NAME…), as `descent sweep --rows`")
    args = p.parse_args(argv)
    try:
        sweep = load_sweep(args.sweep)
        if args.rows is not None:
            sweep = sweep.only(row_names(args.rows))
        if args.workers < 1:
            raise ValueError(f"--workers: at least 1, got {args.workers}")
        jobs, best = [], {}
        for row in sweep.rows:
            for seed in sweep.seeds:
                folder = args.runs / row.name / f"s{seed}"
                if not (folder / RUN_RECORD).is_file():
                    raise ValueError(f"{folder}: no {RUN_RECORD}: the sweep's run is not trained and scored")
                record = json.loads((folder / RUN_RECORD).read_text())
                best.setdefault(row.name, []).append([t["score"] for t in record["tasks"]])
                jobs.append({"row": row.name, "folder": str(folder), "suite": sweep.suite,
                             "tasks": list(sweep.tasks), "episodes": sweep.episodes})  # fmt: skip
    except ValueError as e:
        print(f"bench_checkpoint_choice: error: {e}", file=sys.stderr)
        return 2
    finals = LocalExecutor(args.workers).map(final_scores, jobs)
    final: dict[str, list] = {}
    for job, scores in zip(jobs, finals, strict=True):
        final.setdefault(job["row"], []).append(scores)
    rows = []
    for name in best:
        b, f = np.array(best[name]), np.array(final[name])
        r = {"row": name, "best": summary(b) | {"finished": int((b > 0).sum())},
             "final": summary(f) | {"finished": int((f > 0).sum())},
             "final_minus_best_per_seed": [round(float(x), 4) for x in (f - b).mean(axis=1)]}  # fmt: skip
        rows.append(r)
        for k in ("best", "final"):
            print(f"{name} {k}: mean {r[k]['mean']:.3f} [{r[k]['mean_lo']:.3f}, {r[k]['mean_hi']:.3f}], "
                  f"IQM {r[k]['iqm']:.3f}, {r[k]['finished']} finished")  # fmt: skip
    write_atomic(
        args.out, json.dumps({"sweep": str(args.sweep), "tasks": list(sweep.tasks), "rows": rows}, indent=2)
    )
    return 0


if __name__ == "__main__":
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))  # the workers stopped too
    sys.exit(main())
