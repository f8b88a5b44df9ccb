"""``descent solve``: the minimum-time OCP on a road."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace

from descent_env.physics.params import PRESETS, preset
from descent_env.road.bundled import BUNDLED, load_road


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("solve", help="the minimum-time line, speed and braking on a road")
    p.add_argument("road", help=f"bundled name ({', '.join(BUNDLED)}) or a road file")
    grid = p.add_mutually_exclusive_group()
    grid.add_argument("--nodes", type=int)
    grid.add_argument("--spacing-m", type=float)
    p.add_argument("--preset", default="thesis", choices=sorted(PRESETS))
    p.add_argument("--mu", type=float)
    p.add_argument("--power-w", type=float)
    p.add_argument("--v0-mps", type=float, default=10.0, help="start speed (default 10 m/s)")
    p.add_argument("--gg-margin-mps2", type=float, default=0.0)
    p.add_argument("--lateral-margin-m", type=float, default=0.0)
    p.add_argument("--s-start-m", type=float)
    p.add_argument("--s-end-m", type=float)
    p.add_argument("--fixed-line", metavar="FILE", help="CSV with s_m,n_m: optimise the speed on that line")
    p.add_argument(
        "--window-m",
        type=float,
        default=1000.0,
        help="solve longer courses in overlapping windows of this length (0: one NLP)",
    )
    p.add_argument("--refine", type=int, default=0, metavar="ROUNDS", help="mesh refinement rounds")
    p.add_argument("--max-iter", type=int, default=1000, help="IPOPT's iteration limit (default 1000)")
    p.add_argument("--multi-start", action="store_true", help="also solve from other guesses and compare")
    p.add_argument("--out", metavar="SOL.npz", help="save the solution (and SOL.json, SOL.csv)")
    p.add_argument("--plot", metavar="DIR", help="write the line, profiles and g-g usage figures")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_solve)


def _solve(args: argparse.Namespace) -> int:
    from descent_env.envelope.query import Envelope
    from ocp.min_time import OcpOptions, multi_start, solve_refined

    road = load_road(args.road)
    rider = preset(args.preset)
    rider = replace(
        rider, **{k: v for k, v in (("mu", args.mu), ("max_power_w", args.power_w)) if v is not None}
    )
    fixed = None
    if args.fixed_line:
        from descent_env.road.files import read_csv_columns

        cols = read_csv_columns(args.fixed_line)
        if "s_m" not in cols or "n_m" not in cols:
            raise ValueError(f"{args.fixed_line}: header: needs columns s_m,n_m")
        fixed = (cols["s_m"], cols["n_m"])
    options = OcpOptions(
        nodes=args.nodes, spacing_m=args.spacing_m, s_start_m=args.s_start_m, s_end_m=args.s_end_m,
        v0_mps=args.v0_mps, gg_margin_mps2=args.gg_margin_mps2, lateral_margin_m=args.lateral_margin_m,
        fixed_line=fixed, window_m=args.window_m or None, max_iter=args.max_iter,
    )  # fmt: skip
    say = (lambda msg: None) if args.json else (lambda msg: print(msg, file=sys.stderr, flush=True))
    say(f"[1/3] g-g envelope for {args.preset} (cached after the first build)")
    env = Envelope.for_rider(rider)
    say(f"[2/3] building and solving the OCP on {road.name} ({road.length_m:.0f} m) with IPOPT ...")
    rounds = solve_refined(road, rider, options, envelope=env, rounds=args.refine,
                           progress=lambda line: say(f"      {line}"))  # fmt: skip
    sol = rounds[-1]
    say(f"[3/3] {sol.status} after {sol.iterations} iterations, {sol.solve_wall_s:.1f} s")
    out = sol.summary()
    if args.refine:
        out["refinement"] = [
            {"nodes": r.nodes, "time_s": round(r.time_s, 4), "status": r.status} for r in rounds
        ]
    if args.multi_start:
        say("      multi-start check: three more initial guesses ...")
        out["multi_start"] = multi_start(road, rider, options, envelope=env)
    if args.out:
        path = sol.save(args.out)
        out["out"] = str(path)
        out["csv"] = str(sol.to_csv(path.with_suffix(".csv")))
    if args.plot:
        from ocp.plots import plot_solution

        out["plots"] = [str(p) for p in plot_solution(road, sol, args.plot, env, fixed)]
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for k in ("status", "converged", "time_s", "qss_time_s", "iterations", "solve_wall_s", "nodes",
                  "mean_speed_mps", "max_speed_mps", "braking_share", "accelerating_share"):  # fmt: skip
            print(f"{k:>20}: {out[k]}")
    if not sol.converged:
        print(
            f"descent solve: IPOPT did not converge ({sol.status}); the result is not an optimum",
            file=sys.stderr,
        )
        return 1
    return 0
