"""Argument types of the command line: every number is checked where it enters (finite,
in range), so that bad input is a clear argparse error (exit 2) before any work starts."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from pathlib import Path


def number(
    low: float | None = None,
    high: float | None = None,
    *,
    integer: bool = False,
    low_open: bool = False,
    high_open: bool = False,
) -> Callable[[str], float | int]:
    """An argparse type: a finite number (an integer with ``integer``) within [low, high]
    (open ends with ``low_open`` / ``high_open``); NaN, inf and values outside are refused
    with the range in the message."""
    lo_b, hi_b = "(" if low_open else "[", ")" if high_open else "]"
    span = f"{lo_b}{'-inf' if low is None else f'{low:g}'}, {'inf' if high is None else f'{high:g}'}{hi_b}"
    kind = "an integer" if integer else "a finite number"

    def parse(text: str) -> float | int:
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {kind} in {span}, got {text!r}") from None
        bad = not math.isfinite(value)
        bad |= low is not None and (value <= low if low_open else value < low)
        bad |= high is not None and (value >= high if high_open else value > high)
        if bad:
            raise argparse.ArgumentTypeError(f"expected {kind} in {span}, got {text!r}")
        return value

    parse.__name__ = "integer" if integer else "number"
    return parse


def numbers(
    low: float | None = None, high: float | None = None, *, low_open: bool = False, count: int | None = None
) -> Callable[[str], tuple[float, ...]]:
    """Comma-separated numbers, each as :func:`number`; ``count`` of them when given."""
    one = number(low, high, low_open=low_open)

    def parse(text: str) -> tuple[float, ...]:
        parts = [p for p in text.split(",") if p.strip()]
        if not parts:
            raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}")
        values = tuple(one(p.strip()) for p in parts)
        if count is not None and len(values) != count:
            raise argparse.ArgumentTypeError(f"expected {count} comma-separated numbers, got {text!r}")
        return values

    parse.__name__ = "numbers"
    return parse


def json_table(text: str) -> dict:
    """An argparse type: a JSON object (NaN and infinities refused: JSON has none, and a
    number too large for a float, ``1e999``, is one)."""

    def refuse(constant: str):
        raise argparse.ArgumentTypeError(
            f"expected a JSON object of finite numbers, got {constant} in {text!r}"
        )

    def finite(number: str) -> float:
        value = float(number)
        return value if math.isfinite(value) else refuse(number)

    try:
        value = json.loads(text, parse_constant=refuse, parse_float=finite)
    except json.JSONDecodeError as e:
        raise argparse.ArgumentTypeError(f"expected a JSON object, got {text!r} ({e.msg})") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object, got {text!r}")
    return value


def output_dir(text: str) -> Path:
    """A folder to write into: made now (with its parents) and checked writable, so that a
    long run never fails at its end for want of a place to put its result."""
    import tempfile

    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError as e:
        raise argparse.ArgumentTypeError(f"{text}: cannot write there ({e.strerror or e})") from None
    return path


def output_file(suffix: str) -> Callable[[str], Path]:
    """A file to write: its suffix must be ``suffix``, its folder writable (made now)."""

    def parse(text: str) -> Path:
        path = Path(text)
        if path.suffix.lower() != suffix:
            raise argparse.ArgumentTypeError(f"{text}: expected a {suffix} file name")
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"{text}: is a folder")
        output_dir(str(path.parent) if str(path.parent) else ".")
        return path

    parse.__name__ = f"{suffix} file"
    return parse


def input_file(text: str) -> Path:
    """A file to read: it must exist and be a file (a folder or a missing path is named)."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a folder, not a file")
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"{text}: no such file")
    return path


def input_dir(text: str) -> Path:
    """A folder to read (a run folder): it must exist and be a folder."""
    path = Path(text)
    if path.is_file():
        raise argparse.ArgumentTypeError(f"{text}: is a file, not a folder")
    if not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: no such folder")
    return path
