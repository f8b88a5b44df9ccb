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
