"""``descent ride runs``: find and time the downhill runs of a recorded ride on a road."""

from __future__ import annotations

import argparse
import json

from descent_env.ride import find_runs, map_to_road
from descent_env.roads import BUNDLED, load_road
from descent_env.track import read_gpx


def register(sub: argparse._SubParsersAction) -> None:
    ride = sub.add_parser("ride", help="recorded rides on a road")
    cmds = ride.add_subparsers(dest="ride_command", required=True)
    runs = cmds.add_parser("runs", help="the downhill runs between two gates, timed")
    runs.add_argument("ride", help="a GPX file with timestamps")
    runs.add_argument("--road", required=True, help=f"bundled name ({', '.join(BUNDLED)}) or a road file")
    runs.add_argument("--start-m", type=float, default=None, help="start gate s (default 10 m)")
    runs.add_argument("--end-m", type=float, default=None, help="finish gate s (default 10 m before the end)")
    runs.add_argument(
        "--max-offset-m", type=float, default=15.0, help="fixes farther off the road are ignored"
    )
    runs.add_argument("--json", action="store_true")
    runs.set_defaults(func=_runs)


def _runs(args: argparse.Namespace) -> int:
    road = load_road(args.road)
    start = 10.0 if args.start_m is None else args.start_m
    end = road.length_m - 10.0 if args.end_m is None else args.end_m
    mapped = map_to_road(road, read_gpx(args.ride), args.max_offset_m)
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
