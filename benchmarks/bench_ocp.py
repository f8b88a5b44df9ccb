"""Minimum-time OCP performance, as JSON.

    python benchmarks/bench_ocp.py [--long [--one-nlp]]

* ``l218-like`` at 1,000 nodes from a cold start (target <= 3 s and <= 100 iterations);
* how wall time grows with nodes (250 ... 2,000), and the time change when the grid is
  halved (target < 0.1 %);
* the QSS fixed-path estimate on the centerline (target <= 50 ms), beside the OCP;
* the thesis's safety margins (δ = 1.2 m/s², 0.5 m) on ``l218-like``;
* with ``--long``: the 18 km ``arcalis`` descent at 2 m (target <= 60 s; solved in windows,
  ``--one-nlp`` adds the whole course as one NLP for reference) and the Mount Panorama
  descent (s ≈ 2,800-4,500 m of the bounds file) at 2 m.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import descent_env
from descent_env.envelope.query import Envelope
from descent_env.physics.params import RiderBike
from descent_env.planning.qss import qss_profile
from descent_env.road.bundled import load_road
from descent_env.road.files import road_from_file
from ocp.min_time import OcpOptions, solve_min_time

TRACKS = Path(descent_env.__file__).parent / "data" / "tracks"  # bundled (LGPL-3.0: see its LICENSES.md)


def run(road, options: OcpOptions, env: Envelope) -> dict[str, object]:
    t0 = time.perf_counter()
    sol = solve_min_time(road, env.rider, options, envelope=env)
    wall = time.perf_counter() - t0
    return {
        "nodes": sol.nodes,
        "status": sol.status,
        "converged": sol.converged,
        "time_s": round(sol.time_s, 4),
        "iterations": sol.iterations,
        "total_wall_s": round(wall, 3),
        "solve_wall_s": round(sol.solve_wall_s, 3),
        "build_wall_s": round(sol.build_wall_s, 3),
        "braking_share": round(sol.braking_share, 4),
        "accelerating_share": round(sol.accelerating_share, 4),
        "qss_time_s": round(sol.extra["qss_time_s"], 4),
        "windows": sol.extra.get("windows", 1),
        "max_window_overlap_dv_mps": round(max(sol.extra.get("window_overlap_dv_mps") or [0.0]), 5),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--long", action="store_true")
    ap.add_argument("--one-nlp", action="store_true", help="with --long: also arcalis as one NLP (minutes)")
    args = ap.parse_args()
    env = Envelope.for_rider(RiderBike())
    road = load_road("l218-like")
    out: dict[str, object] = {}
    out["l218_1000_nodes"] = run(road, OcpOptions(nodes=1000), env)
    out["l218_targets"] = {"total_wall_s": 3.0, "iterations": 100}
    scaling = {n: run(road, OcpOptions(nodes=n), env) for n in (250, 500, 1000, 2000)}
    out["scaling_total_wall_s_by_nodes"] = {n: r["total_wall_s"] for n, r in scaling.items()}
    out["scaling_solve_wall_s_by_nodes"] = {n: r["solve_wall_s"] for n, r in scaling.items()}
    t1, t2 = scaling[1000]["time_s"], scaling[2000]["time_s"]
    out["grid_halving_change_pct"] = round(100 * abs(t2 - t1) / t2, 5)
    t0 = time.perf_counter()
    reps = 5
    for _ in range(reps):
        q = qss_profile(road, env, v0_mps=10.0)
    wall_ms = 1000 * (time.perf_counter() - t0) / reps
    out["qss_fixed_path"] = {"wall_ms": round(wall_ms, 2), "time_s": round(q.time_s, 4), "target_ms": 50}
    out["l218_thesis_margins"] = run(
        road, OcpOptions(nodes=1000, gg_margin_mps2=1.2, lateral_margin_m=0.5), env
    )
    if args.long:
        arcalis = load_road("arcalis")
        out["arcalis_2m"] = run(arcalis, OcpOptions(spacing_m=2.0), env)
        if args.one_nlp:  # the reference: the whole course as one NLP
            out["arcalis_2m_one_nlp"] = run(arcalis, OcpOptions(spacing_m=2.0, window_m=None), env)
            a, b = out["arcalis_2m"], out["arcalis_2m_one_nlp"]
            out["arcalis_windows_vs_one_nlp"] = {
                "time_change_pct": round(100 * (a["time_s"] - b["time_s"]) / b["time_s"], 6),
                "wall_ratio": round(a["total_wall_s"] / b["total_wall_s"], 3),
            }
        bounds = TRACKS / "mount_panorama_bounds_3d.csv"
        if bounds.is_file():
            mp = road_from_file(bounds)
            out["mount_panorama_descent_2m"] = run(
                mp, OcpOptions(spacing_m=2.0, s_start_m=2800, s_end_m=4500, v0_mps=15.0), env
            )
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
