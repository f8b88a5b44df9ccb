"""The ``descent`` command line. Each command family lives in its own module with a
``register(subparsers)`` function; this file only assembles them, by name at run time,
so the packages above ``descent_env`` (``ocp``, ``baselines``) plug in without
``descent_env`` importing them."""

from __future__ import annotations

import argparse
import importlib
import sys

from descent_env.errors import RoadDataError

#: Modules that add subcommands, in help order (later packages add theirs here).
COMMAND_MODULES = (
    "descent_env.road_cli",
    "descent_env.gg_cli",
    "descent_env.ride_cli",
    "ocp.cli",
    "ocp.ride_cli",
    "baselines.cli",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="descent",
        description="Minimum-time cycling descents: roads, g-g envelopes, optimal control, RL.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (RoadDataError, ValueError, FileNotFoundError, RuntimeError) as e:
        print(f"descent: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
