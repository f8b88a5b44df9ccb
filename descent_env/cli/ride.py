"""``descent ride runs``: find and time the downhill runs of a recorded ride on a road."""

from __future__ import annotations

import argparse
import json

from descent_env.cli.args import input_file, number
from descent_env.rides.runs import find_runs, map_to_road
from descent_env.road.bundled import BUNDLED, load_road
from descent_env.road.track import read_ride


def ride_commands(sub: argparse._SubParsersAction) -> argparse._SubParsersAction:
    """The ``descent ride`` subcommands, created on first use, for other packages
    (``ocp`` adds ``ride analyse``) to add theirs to."""
    if "ride" not in sub.choices:
        ride = sub.add_parser("ride", help="recorded rides on a road")
        ride.set_defaults(ride_commands=ride.add_subparsers(dest="ride_command", required=True))
    return sub.choices["ride"].get_default("ride_commands")


def add_ride_arguments(p: argparse.ArgumentParser) -> None:
    """The ride, road, gates and offset arguments shared by the ``ride`` commands."""
    p.add_argument("ride", type=input_file, help="a GPX or FIT file with timestamps")
    p.add_argument("--road", required=True, help=f"bundled name ({', '.join(BUNDLED)}) or a road file")
    p.add_argument("--start-m", type=number(0), default=None, help="start gate s (10 m if unset)")
    p.add_argument(
        "--end-m", type=number(0), default=None, help="finish gate s (10 m before the end if unset)"
    )
    p.add_argument(
        "--max-offset-m",
        type=number(0, 500, low_open=True),
        default=15.0,
        help="fixes farther off the road are ignored",
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON")


def gates(args: argparse.Namespace, road) -> tuple[float, float]:
    """The start and finish gates, checked against the road (a gate off it, or the finish
    before the start, is a clear error rather than "0 runs")."""
    start = 10.0 if args.start_m is None else args.start_m
    end = road.length_m - 10.0 if args.end_m is None else args.end_m
    for flag, s in (("--start-m", start), ("--end-m", end)):
        if not 0.0 <= s <= road.length_m:
            raise ValueError(f"{flag} {s:g}: off the road {road.name}, which is {road.length_m:.1f} m long")
    if not start < end:
        raise ValueError(f"--start-m {start:g} must be below --end-m {end:g}")
    return start, end


def register(sub: argparse._SubParsersAction) -> None:
    runs = ride_commands(sub).add_parser("runs", help="the downhill runs between two gates, timed")
    add_ride_arguments(runs)
    runs.set_defaults(func=_runs)


def _runs(args: argparse.Namespace) -> int:
    road = load_road(args.road)
    start, end = gates(args, road)
    mapped = map_to_road(road, read_ride(args.ride), args.max_offset_m)
    runs = find_runs(mapped, start, end)
    out = {
        "road": road.name,
        "start_m": start,
        "end_m": end,
        "runs": [{"t_start_s": round(r.t_start_s, 2), "time_s": round(r.time_s, 3)} for r in runs],
    }
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{len(runs)} runs on {road.name} from s = {start:g} m to {end:g} m")
        for i, r in enumerate(out["runs"], 1):
            print(f"  run {i:2d}: starts {r['t_start_s']:8.1f} s into the ride, {r['time_s']:7.2f} s")
    return 0
