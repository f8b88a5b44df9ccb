"""Errors for bad input: each names the file (or object), the field and the problem."""

from __future__ import annotations


class RoadDataError(ValueError):
    """Road or ride data that cannot be used as given."""

    def __init__(self, where: str, field: str, problem: str) -> None:
        self.where, self.field, self.problem = str(where), field, problem
        super().__init__(f"{where}: {field}: {problem}")
