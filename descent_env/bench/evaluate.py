"""One evaluation entry for any policy: ride every task of a suite's split, score each
against its stored optimum, and report (JSON, CSV, Markdown, a figure).

A policy is a Python callable obs → action (with an optional ``reset()``), or a string:
``path/to/file.py:function`` or ``module:function`` (a callable, or a factory taking the
env and returning one when it is marked ``descent_policy_factory = True``), or any spec a
plug-in resolves through the entry-point group ``descent.policies`` (``baselines``
resolves its controller specs, ``heuristic``, ``line[:DELTA]``, ``ocp...``, ``sb3:RUN``,
and SB3 run folders or zips). Per task: the finish rate, the mean time of the finished
episodes, the gap to the optimum and the score T_opt / T per episode (0 for one that did
not finish), averaged. Tasks run in parallel in local processes or on Ray.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import math
import sys
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import numpy as np

from descent_env.bench.optima import checked_optimum, stored_optima
from descent_env.bench.suite import DEFAULT_SUITE, TEST, Task, tasks
from descent_env.env.scalar import DescentEnv
from descent_env.files import csv_text, write_atomic

POLICY_GROUP = "descent.policies"


@dataclass(frozen=True)
class PolicySource:
    """How to ride a task with a policy: the observation settings it was made for (merged
    under the task's own settings) and ``make(env)`` → a callable obs → action."""

    make: Callable[[DescentEnv], Callable]
    env_kwargs: dict[str, Any] = field(default_factory=dict)


def resolve_policy(policy: str | Callable) -> PolicySource:
    """The :class:`PolicySource` of a callable or a policy string (see the module docstring)."""
    if isinstance(policy, PolicySource):
        return _checked(policy, repr(policy))
    if callable(policy):
        return _from_callable(policy)
    if not isinstance(policy, str) or not policy:
        raise ValueError(f"policy: a callable or a spec string, got {policy!r}")
    target, sep, name = policy.rpartition(":")
    if not target.endswith(".py"):  # (a file is ours to load; everything else may be a plug-in's)
        for ep in sorted(entry_points(group=POLICY_GROUP), key=lambda e: e.name):
            try:
                resolver = ep.load()
            except ImportError as e:
                raise ValueError(
                    f"policy {policy!r}: the policy plug-in {ep.name!r} cannot load ({e})"
                ) from None
            source = resolver(policy)
            if source is not None:
                return _checked(source, policy)
    if not sep or not target or not name.isidentifier():
        raise ValueError(f"policy {policy!r}: not a controller, agent, file.py:function or module:function")
    module = _load_file(target, policy) if target.endswith(".py") else _import(target, policy)
    fn = getattr(module, name, None)
    if not callable(fn):
        raise ValueError(f"policy {policy!r}: {target} has no callable {name!r}")
    return _from_callable(fn)


#: What a policy may set of its env: how it observes and acts (a trained agent's layout).
#: The road, the rider, the start and the conditions are the task's.
POLICY_ENV_FIELDS = ("preview_m", "speed_preview", "line_preview", "heading_scale_rad", "residual_line_scale",
                     "residual_line_margin_mps2", "envelope_action", "ax_scale_mps2",
                     "ay_scale_mps2", "ax_forward_scale_mps2")  # fmt: skip


def _checked(source: PolicySource, label: str) -> PolicySource:
    other = sorted(set(source.env_kwargs) - set(POLICY_ENV_FIELDS))
    if other:
        raise ValueError(
            f"policy {label}: may set only how it observes and acts ({', '.join(POLICY_ENV_FIELDS)}), "
            f"not {other}: the task sets the rest"
        )
    return source


def _from_callable(fn: Callable) -> PolicySource:
    """A callable obs -> action, or a factory env -> callable marked ``descent_policy_factory``."""
    return PolicySource(fn) if getattr(fn, "descent_policy_factory", False) else PolicySource(lambda env: fn)


def _load_file(target: str, policy: str):
    path = Path(target)
    if not path.is_file():
        raise FileNotFoundError(f"{target}: no such policy file (policy {policy!r})")
    folder = str(path.resolve().parent)
    spec = importlib.util.spec_from_file_location(f"descent_policy_{path.stem}_{abs(hash(folder))}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    sys.path.insert(0, folder)  # its own helpers beside it import
    try:
        spec.loader.exec_module(module)  # the user's own code, which they asked us to run
    except Exception as e:
        sys.modules.pop(spec.name, None)
        raise ValueError(f"policy {policy!r}: {target} failed to load ({type(e).__name__}: {e})") from None
    finally:
        sys.path.remove(folder)
    return module


def _import(target: str, policy: str):
    try:
        return importlib.import_module(target)
    except Exception as e:  # (ImportError, or the module's own error while importing)
        raise ValueError(f"policy {policy!r}: cannot import {target!r} ({type(e).__name__}: {e})") from None


def ride(env: DescentEnv, policy: Callable, seed: int) -> dict[str, Any]:
    """One episode: how it ended, its time and where."""
    obs, _ = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset()
    while True:
        obs, _, terminated, truncated, info = env.step(np.asarray(policy(obs), dtype=float))
        if terminated or truncated:
            break
    finished = bool(info["finished"])
    return {
        "seed": seed,
        "finished": finished,
        "crashed": bool(info["crashed"]),
        "time_s": float(info["t_s"]) if finished else None,
        "s_end_m": float(info["s_m"]),
    }


def run_task(
    policy: str | Callable, suite: str, name: str, episodes: int, record: dict | None
) -> dict[str, Any]:
    """Ride one task ``episodes`` times (seeds from the task's first) and score it."""
    task = next(t for t in tasks(suite) if t.name == name)
    source = resolve_policy(policy)
    env = DescentEnv(**{**source.env_kwargs, **task.env_kwargs()})
    act = source.make(env)
    runs = [ride(env, act, task.seeds[0] + k) for k in range(episodes)]
    env.close()
    return score_task(task, runs, record)


def score_task(task: Task, runs: list[dict], record: dict | None) -> dict[str, Any]:
    optimum, why = checked_optimum(task, record)
    times = [r["time_s"] for r in runs if r["finished"]]
    mean_time = float(np.mean(times)) if times else None
    row = {
        "task": task.name,
        "split": task.split,
        "road": task.road,
        "optimal_time_s": optimum,
        "time_s": mean_time,
        "finish_rate": len(times) / len(runs),
        "gap_pct": None if optimum is None or mean_time is None else 100.0 * (mean_time / optimum - 1.0),
        "score": None
        if optimum is None
        else float(np.mean([optimum / r["time_s"] if r["finished"] else 0.0 for r in runs])),  # fmt: skip
        "episodes": len(runs),
        "crash_s_m": [r["s_end_m"] for r in runs if r["crashed"]],
    }
    if why:
        row["note"] = why
    return row


def evaluate(
    policy: str | Callable,
    suite: str = DEFAULT_SUITE,
    split: str = TEST,
    episodes: int = 1,
    workers: int = 1,
    ray_address: str | None = None,
    progress: Callable[[dict], None] | None = None,
) -> dict[str, Any]:
    """Score ``policy`` on every task of ``suite``'s ``split`` (see the module docstring).
    ``workers`` > 1 rides the tasks in that many local processes (a policy given as a
    string; a callable rides in this process), ``ray_address`` on a Ray cluster
    (``"local"`` starts one here)."""
    if isinstance(episodes, bool) or not isinstance(episodes, int) or not 1 <= episodes <= 10_000:
        raise ValueError(f"evaluate: episodes must be an integer in [1, 10000], got {episodes!r}")
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 256:
        raise ValueError(f"evaluate: workers must be an integer in [1, 256], got {workers!r}")
    chosen = tasks(suite, split)
    records = stored_optima(suite)
    label = policy if isinstance(policy, str) else getattr(policy, "__qualname__", repr(policy))
    if isinstance(policy, str):
        resolve_policy(policy)  # a bad spec fails now, before any process starts
    jobs = [(policy, suite, t.name, episodes, records.get(t.name)) for t in chosen]
    rows: list[dict] = []
    if ray_address is not None:
        import ray

        ray.init(address=None if ray_address == "local" else ray_address, ignore_reinit_error=True)
        remote = ray.remote(run_task)
        for row in ray.get([remote.remote(*job) for job in jobs]):
            rows.append(row)
            if progress:
                progress(row)
    elif workers > 1 and isinstance(policy, str):
        import multiprocessing

        with ProcessPoolExecutor(
            min(workers, len(jobs)), mp_context=multiprocessing.get_context("spawn")
        ) as pool:
            for row in pool.map(run_task, *zip(*jobs, strict=True)):
                rows.append(row)
                if progress:
                    progress(row)
    else:
        for job in jobs:
            rows.append(run_task(*job))
            if progress:
                progress(rows[-1])
    scores = [r["score"] for r in rows if r["score"] is not None]
    return {
        "suite": suite,
        "split": split,
        "policy": label,
        "episodes": episodes,
        "mean_score": float(np.mean(scores)) if scores else None,
        "finish_rate": float(np.mean([r["finish_rate"] for r in rows])),
        "tasks": rows,
    }


# ---------------------------------------------------------------------- reports
COLUMNS = ("task", "road", "optimal_time_s", "time_s", "finish_rate", "gap_pct", "score")


def _cell(v: Any, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:.{digits}f}" if isinstance(v, float) else str(v)


def markdown(result: dict[str, Any]) -> str:
    """The result as a Markdown table (a task that did not finish: time —, score 0)."""
    head = ["task", "road", "optimum (s)", "time (s)", "finished", "gap (%)", "score"]
    lines = [
        f"**{result['policy']}** on {result['suite']} `{result['split']}`: mean score "
        f"{_cell(result['mean_score'])}, finish rate {_cell(result['finish_rate'], 2)}",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for r in result["tasks"]:
        cells = [r["task"], r["road"], _cell(r["optimal_time_s"], 2), _cell(r["time_s"], 2),
                 _cell(r["finish_rate"], 2), _cell(r["gap_pct"], 2), _cell(r["score"])]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def table_csv(result: dict[str, Any]) -> str:
    return csv_text(COLUMNS, [[r[c] for c in COLUMNS] for r in result["tasks"]])


def write_report(result: dict[str, Any], folder: str | Path) -> list[Path]:
    """``result.json``, ``result.csv``, ``result.md`` and ``scores.png`` in ``folder``,
    each written atomically."""
    from descent_env.figures import save_figure

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = [
        write_atomic(folder / "result.json", json.dumps(result, indent=2) + "\n"),
        write_atomic(folder / "result.csv", table_csv(result)),
        write_atomic(folder / "result.md", markdown(result)),
    ]
    import matplotlib.figure

    fig = matplotlib.figure.Figure(figsize=(8, 3.6), layout="constrained")
    ax = fig.subplots()
    rows = result["tasks"]
    score = [r["score"] or 0.0 for r in rows]
    bars = ax.bar(range(len(rows)), score, color=["C0" if r["finish_rate"] == 1 else "C3" for r in rows])
    for b, r in zip(bars, rows, strict=True):
        label = (
            "✗" if r["finish_rate"] < 1 else (f"{r['gap_pct']:+.1f} %" if r["gap_pct"] is not None else "")
        )
        ax.annotate(
            label, (b.get_x() + b.get_width() / 2, b.get_height()), ha="center", va="bottom", fontsize=8
        )
    ax.set_xticks(range(len(rows)), [r["task"] for r in rows], rotation=30, ha="right", fontsize=8)
    ax.set_ylim(0, 1.15)
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    ax.set_ylabel("score T_opt / T")
    ax.set_title(f"{result['policy']} on {result['suite']} {result['split']} (red: not always finished)")
    paths.append(save_figure(fig, folder / "scores.png"))
    return paths
