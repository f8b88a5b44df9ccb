"""``descent ride analyse``: each run of a recorded ride against the optimum, the loss split
into line choice and speed/braking, per corner."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

from descent_env.cli.args import number, output_dir
from descent_env.cli.ride import add_ride_arguments, gates, ride_commands
from descent_env.errors import RoadDataError
from descent_env.files import write_atomic, write_csv
from descent_env.physics.params import PRESETS, preset


def register(sub: argparse._SubParsersAction) -> None:
    p = ride_commands(sub).add_parser(
        "analyse", help="each run against the free and the fixed-line optimum: where time is lost"
    )
    add_ride_arguments(p)
    p.add_argument("--preset", default="thesis", choices=sorted(PRESETS), help="the rider and bike")
    p.add_argument("--mu", type=number(0.2, 1.4), help="tyre-road friction (default: the preset's)")
    p.add_argument("--spacing-m", type=number(0.1, 10), default=1.0, help="OCP grid spacing")
    p.add_argument(
        "--line-tolerance-m",
        type=number(0, 20),
        default=None,
        help="how far the fixed-line optimum may stray from the rider's estimated line "
        "(default: the fixes' RMS distance from it; 0 fixes the line)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        type=output_dir,
        help="write analysis.json, runs/segments/corners CSV and figures",
    )
    p.set_defaults(func=_analyse)


def _analyse(args: argparse.Namespace) -> int:
    from descent_env.envelope.query import Envelope
    from descent_env.rides.runs import find_runs, map_to_road
    from descent_env.road.bundled import load_road
    from descent_env.road.track import read_ride
    from ocp.ride_analysis import analyse_run

    road = load_road(args.road)
    rider = preset(args.preset) if args.mu is None else replace(preset(args.preset), mu=args.mu)
    start, end = gates(args, road)
    mapped = map_to_road(road, read_ride(args.ride), args.max_offset_m)
    runs = find_runs(mapped, start, end)
    if not runs:
        where = f"no downhill pass from s = {start:g} m to {end:g} m on {road.name}"
        raise RoadDataError(args.ride, "runs", where)
    env = Envelope.for_rider(rider)
    say = (lambda msg: None) if args.json else (lambda msg: print(msg, file=sys.stderr, flush=True))
    analyses, rows = [], []
    for i, run in enumerate(runs, 1):
        say(f"run {i}/{len(runs)}: {run.time_s:.2f} s; solving the free and the fixed-line optimum ...")
        a = analyse_run(
            road, rider, mapped, run, start, end, env, args.spacing_m, line_tolerance_m=args.line_tolerance_m
        )
        analyses.append(a)
        rows.append({"run": i} | a.summary())
    out = {"ride": str(args.ride), "road": road.name, "start_m": start, "end_m": end, "preset": args.preset}
    out["runs"] = rows
    if args.out:
        from ocp.plots import plot_loss_split, plot_ride_gg, plot_run_analysis

        folder = Path(args.out)
        folder.mkdir(parents=True, exist_ok=True)
        scalar = [{k: v for k, v in r.items() if not isinstance(v, (dict, list))} for r in rows]
        files = [
            write_csv(folder / "runs.csv", scalar),
            write_csv(folder / "segments.csv", [{"run": r["run"]} | s for r in rows for s in r["segments"]]),
            write_csv(folder / "corners.csv", [{"run": r["run"]} | c for r in rows for c in r["corners"]]),
            plot_loss_split(rows, folder / "loss_split.png", f"{road.name}: where each run loses time"),
        ]
        for i, a in enumerate(analyses, 1):
            files.append(plot_run_analysis(road, a, folder / f"run_{i:02d}.png", f"{road.name}, run {i}"))
            gg_title = f"{road.name}, run {i}: grip used, 90th percentile {rows[i - 1]['grip_usage_p90']:.2f}"
            files.append(plot_ride_gg(road, a, env, folder / f"run_{i:02d}_gg.png", gg_title))
        out["files"] = [str(f) for f in files]
        write_atomic(folder / "analysis.json", json.dumps(out, indent=2))
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{len(runs)} runs on {road.name}, s = {start:g}..{end:g} m ({args.preset})")
        print("  run   rider  optimum  own line    loss = line + speed")
        for r in rows:
            print(
                f"  {r['run']:3d} {r['time_s']:7.2f} {r['optimal_time_s']:8.2f}"
                f" {r['fixed_line_optimal_time_s']:9.2f}   {r['loss_s']:6.2f} ="
                f" {r['line_loss_s']:5.2f} + {r['speed_loss_s']:5.2f}"
            )
    failed = [r["run"] for r in rows if not r["converged"]]
    if failed:
        print(
            f"descent ride analyse: IPOPT did not converge for runs {failed}; their optima are not optima",
            file=sys.stderr,
        )
        return 1
    return 0
