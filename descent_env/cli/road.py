"""``descent road info|plot``: inspect a bundled road or a road file."""

from __future__ import annotations

import argparse
import json

from descent_env.cli.args import number, output_file
from descent_env.road.bundled import BUNDLED, load_road
from descent_env.road.ribbon import Road


def register(sub: argparse._SubParsersAction) -> None:
    road = sub.add_parser("road", help="inspect a road: bundled name or file")
    cmds = road.add_subparsers(dest="road_command", required=True)

    info = cmds.add_parser("info", help="length, drop, grades, radius, smoothing")
    _road_args(info)
    info.add_argument("--json", action="store_true", help="print JSON")
    info.add_argument("--plot", metavar="FILE.png", type=output_file(".png"), help="also draw the road")
    info.set_defaults(func=_info)

    plot = cmds.add_parser("plot", help="plan view, elevation, curvature, bank, grade")
    _road_args(plot)
    plot.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="FILE.png",
        type=output_file(".png"),
        help="the figure to write",
    )
    plot.set_defaults(func=_plot)

    lst = cmds.add_parser("list", help="the bundled roads")
    lst.add_argument("--json", action="store_true", help="print JSON")
    lst.set_defaults(func=_list)


def _road_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("road", help=f"bundled name ({', '.join(BUNDLED)}) or a file (.csv, .gpx, .kml)")
    p.add_argument(
        "--width-m", type=number(0.5, 50), help="total width when the file gives none (3 m if unset)"
    )
    p.add_argument("--spacing-m", type=number(0.05, 20), help="grid spacing of the road (1 m if unset)")


def _load(args: argparse.Namespace) -> Road:
    opts = {k: v for k, v in (("width_m", args.width_m), ("spacing_m", args.spacing_m)) if v is not None}
    return load_road(args.road, **opts)


def _info(args: argparse.Namespace) -> int:
    road = _load(args)
    summary = road.summary()
    if args.plot:
        from descent_env.figures import plot_road

        summary["plot"] = str(plot_road(road, args.plot))
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        for key, value in summary.items():
            print(f"{key:>22}: {value}")
    return 0


def _plot(args: argparse.Namespace) -> int:
    from descent_env.figures import plot_road

    print(plot_road(_load(args), args.output))
    return 0


def _list(args: argparse.Namespace) -> int:
    if args.json:
        print(
            json.dumps(
                [
                    {"name": r.name, "description": r.description, "licence": r.licence}
                    for r in BUNDLED.values()
                ],
                indent=2,
            )
        )
        return 0
    for r in BUNDLED.values():
        print(f"{r.name:>12}  {r.description}\n{'':>14}licence: {r.licence}")
    return 0
