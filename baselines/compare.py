"""Controllers against the OCP optimum on one road: a table and the profiles."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from baselines.controllers import env_for, make_controller, solve_for_env
from baselines.rollout import rollout, summarise
from descent_env.env import DescentEnv
from descent_env.files import write_atomic, write_csv


def compare(
    road: str,
    specs: list[str],
    episodes: int = 1,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    out: str | Path | None = None,
) -> dict[str, Any]:
    """Each controller's episodes on ``road`` against the optimum of the same task (the
    OCP with the env's rider, start and margins). Rows: ``controller, time_s, gap_pct``
    (mean finished time over the optimum's, in %), ``finish_rate, braking_share,
    max_abs_ay_mps2, clip_share``; the first row is the optimum. With ``out``: CSV, JSON and
    figures (speed, line and g-g usage against s)."""
    env = DescentEnv(**{"road": road, **(env_kwargs or {})})
    optimum = solve_for_env(env)
    rows = [
        {
            "controller": "OCP optimum",
            "time_s": round(optimum.time_s, 3),
            "gap_pct": 0.0,
            "finish_rate": 1.0,
            "braking_share": round(optimum.braking_share, 4),
            "max_abs_ay_mps2": round(float(np.abs(optimum.ay_mps2).max()), 3),
            "clip_share": None,
            "crash_rate": 0.0,
            "crash_s_m": None,
        }
    ]
    traces = {}
    for spec in specs:
        ridden = env_for(spec, **{"road": road, **(env_kwargs or {})})  # the task as spec observes it
        episodes_rows = rollout(ridden, make_controller(spec, ridden), episodes, seed, trace=True)
        summary = summarise(episodes_rows)
        t = summary["mean_time_s"]
        rows.append(
            {
                "controller": spec,
                "time_s": None if t is None else round(t, 3),
                "gap_pct": None if t is None else round(100 * (t / optimum.time_s - 1), 3),
                "finish_rate": summary["finish_rate"],
                "braking_share": round(float(np.mean([r["braking_share"] for r in episodes_rows])), 4),
                "max_abs_ay_mps2": round(float(np.max([r["max_abs_ay_mps2"] for r in episodes_rows])), 3),
                "clip_share": round(summary["mean_clip_share"], 4),
                "crash_rate": summary["crash_rate"],
                "crash_s_m": _mean_or_none([r["s_end_m"] for r in episodes_rows if r["crashed"]]),
            }
        )
        traces[spec] = {**episodes_rows[0]["trace"], "crashed": episodes_rows[0]["crashed"]}
    result = {"road": env.road.name, "optimum": optimum.summary(), "rows": rows}
    if out is not None:
        folder = Path(out)
        folder.mkdir(parents=True, exist_ok=True)
        write_csv(folder / "compare.csv", rows)
        result["figures"] = [str(p) for p in plot_compare(env, optimum, traces, folder)]
        write_atomic(folder / "compare.json", json.dumps(result, indent=2, default=str))
    env.close()
    return result


def plot_compare(env: DescentEnv, optimum, traces: dict[str, dict], folder: Path) -> list[Path]:
    """speed.png (v against s), line.png (n against s between the edges), usage.png; a
    controller whose first episode crashed ends in an ✗ where it left the road."""
    from descent_env.figures import pyplot, save_figure

    plt = pyplot()
    road = env.road
    paths = []
    for name, key, label in (
        ("speed.png", "v_mps", "v [km/h]"),
        ("line.png", "n_m", "n [m] (+ left)"),
        ("usage.png", "usage", "g-g usage"),
    ):
        fig, ax = plt.subplots(figsize=(12, 4.5), constrained_layout=True)
        scale = 3.6 if key == "v_mps" else 1.0
        ref = optimum.v_mps if key == "v_mps" else optimum.n_m if key == "n_m" else optimum.usage
        ax.plot(optimum.s_m, scale * ref, "k-", lw=1.6, label=f"OCP optimum {optimum.time_s:.1f} s")
        for k, (spec, tr) in enumerate(traces.items()):
            crash = " (crashed ✗)" if tr["crashed"] else ""
            ax.plot(tr["s_m"], scale * tr[key], lw=1.0, color=f"C{k}", label=f"{spec}{crash}")
            if tr["crashed"]:  # where it left the road
                ax.plot(tr["s_m"][-1], scale * tr[key][-1], "x", color=f"C{k}", ms=10, mew=2)
        if key == "n_m":
            ax.plot(road.s_m, road.width_left_m, "k:", lw=0.7)
            ax.plot(road.s_m, -road.width_right_m, "k:", lw=0.7)
        ax.set_xlabel("s [m]")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax.set_title(f"{road.name}: controllers against the optimum")
        paths.append(save_figure(fig, folder / name))
    return paths


def _mean_or_none(values: list[float]) -> float | None:
    return round(float(np.mean(values)), 1) if values else None
