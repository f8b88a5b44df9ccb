"""The MPC's targets (issue 17), measured in one run on this machine, alone (solve times
are wall times: run nothing else beside it).

    python benchmarks/bench_mpc.py [--out DIR] [--quick]

1. l218-like, nominal: the closed-loop time against the stored optimum (gap %), and the
   solves at a 150 m horizon (median, p95, max ms; real-time factor at p95; late and
   failed solves), re-planning every step and every 2 steps (the default).
2. l218-like at μ −20 % (the env's rider at 0.8 μ, the controllers' model the nominal
   one): the nominal MPC, the nominal MPC with a larger g-g margin, mpc-adaptive, and the
   oracle (the same MPC told the wet rider); the wet optimum (OCP) as the reference.
3. Every bundled real road of ``descent-v1`` (nominal): the closed-loop gap to its stored
   optimum and its solve figures.
The table goes to stdout and, with ``--out``, to DIR/mpc.json and DIR/mpc.md.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

from baselines.rollout import rollout, summarise
from descent_env.bench.optima import checked_optimum, stored_optima
from descent_env.bench.suite import task, tasks
from descent_env.env import DescentEnv
from descent_env.files import write_atomic
from descent_env.physics.params import preset
from ocp.mpc import MpcController, MpcOptions

FIGURES = ("solve_ms_median", "solve_ms_p95", "solve_ms_max", "realtime_factor_p95", "late_solves",
           "failed_solves", "fallback_steps")  # fmt: skip


def ride(label: str, env: DescentEnv, options: MpcOptions, optimum_s: float | None) -> dict:
    t0 = time.perf_counter()
    summary = summarise(rollout(env, MpcController(env, options)))
    t = summary["mean_time_s"]
    row = {
        "case": label,
        "road": env.road.name,
        "finished": summary["finish_rate"] == 1.0,
        "time_s": t,
        "optimal_time_s": optimum_s,
        "gap_pct": None if t is None or optimum_s is None else 100 * (t / optimum_s - 1),
        **{k: summary[k] for k in FIGURES},
        "wall_s": time.perf_counter() - t0,
    }
    print(
        f"{label:34s} {'finished' if row['finished'] else 'NOT FINISHED':12s} "
        f"gap {_pct(row['gap_pct'])}  solve median {row['solve_ms_median']:6.1f} ms  p95 "
        f"{row['solve_ms_p95']:6.1f}  max {row['solve_ms_max']:7.1f}  "
        f"RTF p95 {row['realtime_factor_p95']:5.1f}  "
        f"late {row['late_solves']}  failed {row['failed_solves']}  ({row['wall_s']:.0f} s)",
        flush=True,
    )
    return row


def _pct(x: float | None) -> str:
    return "   —   " if x is None else f"{x:+6.2f} %"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path)
    p.add_argument("--quick", action="store_true", help="parts 1 and 2 only")
    args = p.parse_args(argv)
    stored = stored_optima("descent-v1")

    def optimum(name: str) -> float | None:  # the stored optimum, if it still belongs to its task
        return checked_optimum(task("descent-v1", name), stored.get(name))[0]

    rows = []
    base = MpcOptions()

    # 1. l218-like nominal
    env = DescentEnv(road="l218-like")
    t_opt = optimum("l218-like")
    rows.append(ride("l218-like, re-plan every step", env, replace(base, replan_every=1), t_opt))
    rows.append(ride("l218-like (default: every 2 steps)", env, base, t_opt))

    # 2. μ −20 % with the nominal model
    from ocp.min_time import OcpOptions, solve_min_time

    nominal = preset("thesis")
    wet_mu = 0.8 * nominal.mu
    wet_env = DescentEnv(road="l218-like", rider=nominal, mu_range=(wet_mu, wet_mu))
    wet = replace(nominal, mu=wet_mu)
    best = solve_min_time(wet_env.road, wet, OcpOptions(spacing_m=2.0, v0_mps=wet_env.config.v0_mps),
                          envelope=wet_env.base_envelope)  # fmt: skip
    wet_opt = best.time_s if best.converged else None
    told = DescentEnv(road="l218-like", rider=wet)
    oracle = ride("μ −20 %: oracle (told μ)", told, base, wet_opt)
    rows.append(oracle)
    rows.append(ride("μ −20 %: nominal model", wet_env, base, wet_opt))
    rows.append(ride("μ −20 %: nominal, g-g margin 1.5", wet_env, replace(base, gg_margin_mps2=1.5), wet_opt))
    adaptive = ride("μ −20 %: mpc-adaptive", wet_env, replace(base, adaptive=True), wet_opt)
    rows.append(adaptive)
    if oracle["time_s"] and adaptive["time_s"]:
        print(f"mpc-adaptive against the oracle: {100 * (adaptive['time_s'] / oracle['time_s'] - 1):+.2f} %")

    # 3. the bundled real roads
    if not args.quick:
        for t in tasks("descent-v1", "test"):
            if t.conditions or t.mu_scale != 1.0:
                continue
            rows.append(ride(t.name, DescentEnv(**t.env_kwargs()), base, optimum(t.name)))

    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        write_atomic(args.out / "mpc.json", json.dumps(rows, indent=2))
        head = ["case", "finished", "gap_pct", *FIGURES]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for r in rows:
            cells = [r["case"], "yes" if r["finished"] else "**no**", _pct(r["gap_pct"]).strip()]
            cells += [f"{r[k]:.1f}" if isinstance(r[k], float) else str(r[k]) for k in FIGURES]
            lines.append("| " + " | ".join(cells) + " |")
        write_atomic(args.out / "mpc.md", "\n".join(lines) + "\n")
        print(f"wrote {args.out / 'mpc.json'} and {args.out / 'mpc.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
