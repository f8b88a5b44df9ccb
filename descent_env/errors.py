"""Errors for bad input: each names the file (or object), the field and the problem."""

from __future__ import annotations


class RoadDataError(ValueError):
    """Road or ride data that cannot be used as given."""

    def __init__(self, where: str, field: str, problem: str) -> None:
        self.where, self.field, self.problem = str(where), field, problem
        super().__init__(f"{where}: {field}: {problem}")


def check_finite(values, where: str, field: str, locate=lambda i: f"at index {i}") -> None:
    """Raise a RoadDataError naming the first non-finite value (``locate`` words its place)."""
    import numpy as np

    bad = ~np.isfinite(values)
    if bad.any():
        i = int(np.argmax(bad.reshape(len(bad), -1).any(axis=1)) if bad.ndim > 1 else np.argmax(bad))
        raise RoadDataError(where, field, f"non-finite value {np.asarray(values)[i].tolist()} {locate(i)}")


def check_number(
    where: str,
    value: object,
    low: float,
    high: float,
    *,
    integer: bool = False,
    low_open: bool = False,
    optional: bool = False,
) -> None:
    """Raise ``ValueError("<where>: must ..., got <value>")`` unless ``value`` is a finite
    number (an integer with ``integer``) in [low, high] ((low, high] with ``low_open``);
    None passes when ``optional``. ``where`` names the field, e.g. ``EnvConfig.ds_m``."""
    import math
    import numbers

    if value is None and optional:
        return
    kind = "an integer" if integer else "a finite number"
    if isinstance(value, bool):
        raise ValueError(f"{where}: must be {kind}, got {value!r}")
    if not isinstance(value, numbers.Integral if integer else numbers.Real):
        if not (integer and isinstance(value, numbers.Real) and float(value).is_integer()):
            raise ValueError(f"{where}: must be {kind}, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{where}: must be {kind}, got {value!r}")
    if value < low or value > high or (low_open and value == low):
        raise ValueError(f"{where}: must lie in {'(' if low_open else '['}{low:g}, {high:g}], got {value!r}")


def check_known_fields(table: dict, keys: set[str], where: str) -> None:
    """Raise ``ValueError("<where>: unknown field(s) [...]; the fields are ...")`` unless
    every key of ``table`` is one of ``keys``."""
    unknown = sorted(set(table) - keys)
    if unknown:
        raise ValueError(f"{where}: unknown field(s) {unknown}; the fields are {', '.join(sorted(keys))}")


def check_range_pair(where: str, value: object, low: float, high: float, *, optional: bool = True) -> None:
    """A (low, high) pair of finite numbers within [low, high], the first not above the second."""
    if value is None and optional:
        return
    if not isinstance(value, tuple | list) or len(value) != 2:
        raise ValueError(f"{where}: must be a (low, high) pair, got {value!r}")
    for v in value:
        check_number(where, v, low, high)
    if value[0] > value[1]:
        raise ValueError(f"{where}: low must not exceed high, got {value!r}")
