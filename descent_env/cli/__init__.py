"""The ``descent`` command line.

Each command family lives in its own module with a ``register(subparsers)`` function,
declared as an entry point of the group ``descent.commands`` (``pyproject.toml``): this
module finds them at run time, so the packages above ``descent_env`` (``ocp``,
``baselines``) plug in without ``descent_env`` naming them. Registering only defines
arguments; each command imports what it needs (CasADi, torch) when it runs, so
``descent road ...`` loads neither.

Every command exits 0 on success, 1 when a solver did not converge (the result is not an
optimum), 2 on bad input (a clear message naming the file, field and value; never a
traceback), 130 when interrupted.

May import: anything in ``descent_env`` (the command room sits on top).
"""

from __future__ import annotations

import argparse
import os
import sys
from importlib.metadata import PackageNotFoundError, entry_points, version

from descent_env.errors import RoadDataError

ENTRY_POINT_GROUP = "descent.commands"


class DefaultsFormatter(argparse.HelpFormatter):
    """Help that shows each option's default, where it has one worth showing (not for
    flags, required options, or options whose help says what an unset value means)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "default" in text
            or action.required
            or not action.option_strings
            or default is None
            or default is False
            or default is argparse.SUPPRESS
            or (isinstance(default, list) and not default)
        ):
            return text
        shown = ",".join(f"{v:g}" for v in default) if isinstance(default, tuple) else "%(default)s"
        return f"{text} (default: {shown})"


class DescentParser(argparse.ArgumentParser):
    """Every parser of the command line shows its defaults in ``--help``."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", DefaultsFormatter)
        super().__init__(*args, **kwargs)


def package_version() -> str:
    try:
        return version("descent")
    except PackageNotFoundError:  # a source tree that was never installed
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    parser = DescentParser(
        prog="descent",
        description="Minimum-time cycling descents: roads, g-g envelopes, optimal control, RL benchmark.",
        epilog="Exit status: 0 done, 1 a solver did not converge, 2 bad input, 130 interrupted.",
    )
    parser.add_argument("--version", action="version", version=f"descent {package_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    plugins = sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda ep: ep.name)
    if not plugins:
        parser.error("no commands are registered: install the package (pip install -e .)")
    for ep in plugins:
        ep.load()(sub)
    return parser


def _terminate(signum, frame) -> None:  # SIGTERM as an exception: files being written are cleaned up
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    import signal
    import threading

    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return _run(argv)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _run(argv: list[str] | None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as e:  # --help, --version (0) and argparse's own errors (2), as a return value
        return int(e.code or 0) if not isinstance(e.code, str) else 2
    try:
        return int(args.func(args) or 0)
    except (RoadDataError, ValueError, FileNotFoundError, FileExistsError, IsADirectoryError,
            NotADirectoryError, PermissionError, RuntimeError, argparse.ArgumentTypeError) as e:  # fmt: skip
        print(f"descent: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("descent: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (`descent ... | head`): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
