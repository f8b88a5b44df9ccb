"""The reference optima stored with the package (``descent_env/data/bench/<suite>.json``):
per task the OCP's minimum time, its solver options and grid, the package version and the
task's content hash. A stored figure is given out only while the hash still matches."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from descent_env.bench.suite import Task

OPTIMA_DIR = Path(__file__).resolve().parents[1] / "data" / "bench"


def optima_file(suite: str) -> Path:
    return OPTIMA_DIR / f"{suite}.json"


def stored_optima(suite: str) -> dict[str, dict[str, Any]]:
    """The stored records of ``suite`` by task name (empty when none are stored)."""
    path = optima_file(suite)
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return dict(data["tasks"])
    except (ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{path}: not an optima file of the suite ({e})") from None


def checked_optimum(task: Task, record: dict[str, Any] | None) -> tuple[float | None, str]:
    """(the stored optimal time, "") when ``record`` belongs to ``task`` as it is now;
    else (None, why not)."""
    if not task.has_optimum:
        return None, "a distribution of roads: no one optimum"
    if record is None:
        return None, "no optimum stored for this task (descent bench verify --update)"
    why = mismatch(task, record)
    if why:
        return None, f"the stored optimum belongs to another version of the task ({why}): no gap reported"

    time_s = record.get("optimal_time_s")
    if not isinstance(time_s, int | float) or not time_s > 0:
        return None, f"the stored record has no optimal time ({time_s!r})"
    return float(time_s), ""


FINGERPRINT_RTOL = 1e-6


def mismatch(task: Task, record: dict[str, Any]) -> str:
    """Why ``record`` is not of ``task`` as it is now ("" when it is): its hash, or a
    fingerprint integral off by more than 1e-6 (relative)."""
    now = task.content_hash()
    if record.get("hash") != now:
        return f"hash {record.get('hash')}, now {now}"
    stored = record.get("fingerprint")
    if not isinstance(stored, dict):
        return "no fingerprint stored"
    for key, value in task.fingerprint().items():
        old = stored.get(key)
        if not isinstance(old, int | float) or abs(old - value) > FINGERPRINT_RTOL * max(abs(value), 1.0):
            return f"{key} {old!r}, now {value:.9g}"
    return ""
