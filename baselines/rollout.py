"""Rolling controllers out in the env: per episode its time, how it ended, how often the
envelope clipped the request; optionally the trace for plots."""

from __future__ import annotations

import numpy as np

from descent_env.env import DescentEnv


def rollout(env: DescentEnv, controller, episodes: int = 1, seed: int = 0, trace: bool = False) -> list[dict]:
    """``episodes`` episodes seeded ``seed, seed + 1, ...``; one dict each: ``time_s``,
    ``return``, ``finished``, ``crashed``, ``stalled``, ``clip_share`` (share of steps whose
    request the envelope clipped), ``max_abs_ay_mps2``, ``braking_share`` (share of the
    distance with applied a_x < −0.1 m/s²), ``mu`` (the episode's friction), a
    controller's own figures (its ``stats()``: the MPC's solve times and counts) and, with
    ``trace``, arrays ``s_m, n_m, v_mps, ax_mps2, ay_mps2, usage``."""
    if episodes < 1:
        raise ValueError(f"rollout: episodes must be >= 1, got {episodes}")
    rows = []
    for k in range(episodes):
        obs, info = env.reset(seed=seed + k)
        if hasattr(controller, "reset"):
            controller.reset()
        total, clipped, steps = 0.0, 0, 0
        s, n, v, ax, ay, usage = [info["s_m"]], [env.state[0]], [env.state[2]], [], [], []
        while True:
            obs, reward, terminated, truncated, info = env.step(controller(obs))
            total += reward
            steps += 1
            clipped += info["clipped"]
            s.append(info["s_m"]), n.append(info["n_m"]), v.append(info["v_mps"])
            (
                ax.append(info["applied_ax_mps2"]),
                ay.append(info["applied_ay_mps2"]),
                usage.append(info["usage"]),
            )
            if terminated or truncated:
                break
        ds = np.diff(s)
        row = {
            "episode": k,
            "seed": seed + k,
            "time_s": float(info["t_s"]),
            "return": float(total),
            "finished": bool(info["finished"]),
            "crashed": bool(info["crashed"]),
            "stalled": bool(info["stalled"]),
            "steps": steps,
            "clip_share": clipped / steps,
            "max_abs_ay_mps2": float(np.max(np.abs(ay))),
            "braking_share": float(np.sum(ds[np.asarray(ax) < -0.1]) / max(np.sum(ds), 1e-9)),
            "mu": float(env.envelope.rider.mu),
            "s_end_m": float(s[-1]),
        }
        if hasattr(controller, "stats"):
            row.update(controller.stats())
        if trace:
            row["trace"] = {
                "s_m": np.asarray(s[1:]),
                "n_m": np.asarray(n[1:]),
                "v_mps": np.asarray(v[1:]),
                "ax_mps2": np.asarray(ax),
                "ay_mps2": np.asarray(ay),
                "usage": np.asarray(usage),
            }
        rows.append(row)
    return rows


#: How :func:`summarise` pools a controller's per-episode figures over the episodes.
POOLED = {"solve_ms_median": np.median, "solve_ms_p95": np.max, "solve_ms_max": np.max,
          "realtime_factor_p95": np.min, "solves": np.sum, "late_solves": np.sum, "failed_solves": np.sum,
          "fallback_steps": np.sum}  # fmt: skip


def summarise(rows: list[dict]) -> dict:
    """``mean_time_s`` over the finished episodes (None if none), ``finish_rate``, rates
    of crashes and stalls, mean clip share; a controller's figures (:data:`POOLED`: the
    median of the episodes' median solve times, the worst p95 and maximum, the lowest
    real-time factor, the sums of the counts)."""
    finished = [r["time_s"] for r in rows if r["finished"]]
    pooled = {k: f([r[k] for r in rows]).item() for k, f in POOLED.items() if all(k in r for r in rows)}
    return {
        **pooled,
        "episodes": len(rows),
        "finish_rate": len(finished) / len(rows),
        "crash_rate": sum(r["crashed"] for r in rows) / len(rows),
        "stall_rate": sum(r["stalled"] for r in rows) / len(rows),
        "mean_time_s": float(np.mean(finished)) if finished else None,
        "best_time_s": float(np.min(finished)) if finished else None,
        "mean_return": float(np.mean([r["return"] for r in rows])),
        "mean_clip_share": float(np.mean([r["clip_share"] for r in rows])),
    }
