"""``descent solve``: the minimum-time OCP on a road."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace

from descent_env.cli.args import input_file, number, output_dir, output_file
from descent_env.physics.params import PRESETS, preset
from descent_env.road.bundled import BUNDLED, load_road

MAX_NODES = 200_000  # about 5 GB of IPOPT's memory; arcalis at 1 m needs 18,400


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("solve", help="the minimum-time line, speed and braking on a road")
    p.add_argument("road", help=f"bundled name ({', '.join(BUNDLED)}) or a road file")
    grid = p.add_mutually_exclusive_group()
    grid.add_argument(
        "--nodes",
        type=number(3, MAX_NODES, integer=True),
        help="grid nodes over the course (default: a node every 2 m)",
    )
    grid.add_argument(
        "--spacing-m",
        type=number(0, 50, low_open=True),
        help="grid spacing (default 2 m; at most 30° of the tightest bend a step)",
    )
    p.add_argument("--preset", default="thesis", choices=sorted(PRESETS), help="the rider and bike")
    p.add_argument("--mu", type=number(0.2, 1.4), help="tyre-road friction (default: the preset's)")
    p.add_argument("--power-w", type=number(0, 3000), help="the rider's power (default: the preset's)")
    p.add_argument("--v0-mps", type=number(0, 40, low_open=True), default=10.0, help="start speed")
    p.add_argument(
        "--gg-margin-mps2",
        type=number(0, 10),
        default=0.0,
        help="safety margin on the g-g envelope (the thesis's: 1.2)",
    )
    p.add_argument(
        "--lateral-margin-m",
        type=number(0, 10),
        default=0.0,
        help="kept clear of each road edge (the thesis's: 0.5)",
    )
    p.add_argument("--s-start-m", type=number(0), help="start of the segment to solve (default: the road's)")
    p.add_argument("--s-end-m", type=number(0), help="end of the segment (default: the road's end)")
    p.add_argument(
        "--fixed-line",
        metavar="FILE",
        type=input_file,
        help="CSV with s_m,n_m: optimise the speed on that line",
    )
    p.add_argument(
        "--window-m",
        type=number(0),
        default=1000.0,
        help="courses longer than 4 windows are solved in overlapping windows (0: one NLP)",
    )
    p.add_argument(
        "--refine",
        type=number(0, 5, integer=True),
        default=0,
        metavar="ROUNDS",
        help="mesh refinement rounds",
    )
    p.add_argument(
        "--max-iter", type=number(1, 100_000, integer=True), default=1000, help="IPOPT's iteration limit"
    )
    p.add_argument("--multi-start", action="store_true", help="also solve from other guesses and compare")
    p.add_argument(
        "--out", metavar="SOL.npz", type=output_file(".npz"), help="save the solution (and SOL.json, SOL.csv)"
    )
    p.add_argument(
        "--plot",
        metavar="DIR",
        type=output_dir,
        help="write ROAD_line.png, ROAD_profiles.png, ROAD_gg_usage.png into DIR",
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON")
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
        nodes=args.nodes,
        spacing_m=args.spacing_m,
        s_start_m=args.s_start_m,
        s_end_m=args.s_end_m,
        v0_mps=args.v0_mps,
        gg_margin_mps2=args.gg_margin_mps2,
        lateral_margin_m=args.lateral_margin_m,
        fixed_line=fixed,
        window_m=args.window_m or None,
        max_iter=args.max_iter,
    )
    say = (lambda msg: None) if args.json else (lambda msg: print(msg, file=sys.stderr, flush=True))
    say(f"[1/3] g-g envelope for {args.preset} (cached after the first build)")
    env = Envelope.for_rider(rider)
    a = road.s_m[0] if args.s_start_m is None else args.s_start_m
    b = road.s_m[-1] if args.s_end_m is None else args.s_end_m
    say(f"[2/3] the OCP on {road.name}, s = {a:.0f}-{b:.0f} m ({b - a:.0f} m): building, solving (IPOPT) ...")
    rounds = solve_refined(
        road, rider, options, envelope=env, rounds=args.refine, progress=lambda line: say(f"      {line}")
    )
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
