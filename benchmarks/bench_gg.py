"""g-g envelope performance and accuracy, as JSON.

    python benchmarks/bench_gg.py [--conditions 2000] [--skip-accuracy]

* database build time for the thesis rider, per braking strategy (target <= 30 s, 2 cores);
* throughput of the vectorised boundary radius (the database's polar form about its interior
  point; target >= 5e6 conditions·directions/s), of the thesis's radius from a = 0 (a ray
  cast, for plots and limits), and
  of ``clip`` and ``usage`` (target >= 1e6/s), each beside one full-NLP solve measured in
  the same run, as the ratio (queries per NLP solve time);
* the database against the full NLP at ``--conditions`` random conditions per strategy.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from descent_env.envelope.build import build_table
from descent_env.envelope.model import solve_boundary
from descent_env.envelope.query import Envelope
from descent_env.envelope.verify import compare_with_nlp
from descent_env.physics.loads import Loads
from descent_env.physics.params import BRAKING_STRATEGIES, RiderBike


def rate(fn, n: int, repeat: int = 3) -> float:
    best = min(_timed(fn) for _ in range(repeat))
    return n / best


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--conditions", type=int, default=2000)
    ap.add_argument("--skip-accuracy", action="store_true")
    args = ap.parse_args()
    out: dict[str, object] = {}

    build = {}
    for braking in BRAKING_STRATEGIES:
        t0 = time.perf_counter()
        build_table(RiderBike(braking=braking))
        build[braking] = round(time.perf_counter() - t0, 2)
    out["build_s"] = build
    out["build_target_s"] = 30.0

    env = Envelope.for_rider(RiderBike())
    rng = np.random.default_rng(0)
    loads1 = Loads.on_road(12.0, 0.06, 0.02)
    t0 = time.perf_counter()
    n_nlp = 50
    for a in rng.uniform(-np.pi, np.pi, n_nlp):
        solve_boundary(env.rider, loads1, float(a))
    nlp_s = (time.perf_counter() - t0) / n_nlp
    out["nlp_solve_ms"] = round(1000 * nlp_s, 3)

    n = 1_000_000
    v = rng.uniform(3, 30, n)
    loads = Loads.on_road(v, rng.uniform(-0.2, 0.2, n), rng.uniform(-0.1, 0.1, n))
    alpha = rng.uniform(-np.pi, np.pi, n)
    loads_sub = Loads.on_road(v[:20_000], 0.05, 0.0)
    ax, ay = rng.uniform(-8, 4, n), rng.uniform(-8, 8, n)
    radius_rate = rate(lambda: env.radius(alpha, loads), n)
    origin_rate = rate(lambda: env.radius_from_origin(alpha[:20_000], loads_sub), 20_000, repeat=1)
    clip_rate = rate(lambda: env.clip(ax, ay, loads), n)
    usage_rate = rate(lambda: env.usage(ax, ay, loads), n)
    # the whole envelope of one condition, 72 directions, many conditions at once
    m = 20_000
    lm = Loads.on_road(v[:m, None], 0.05, 0.0)
    envelope_rate = rate(
        lambda: env.radius(np.linspace(-np.pi, np.pi, 72, endpoint=False)[None, :], lm), m * 72
    )
    out["throughput_per_s"] = {
        "radius": round(radius_rate),
        "radius_72_directions_x_conditions": round(envelope_rate),
        "radius_from_origin_ray_cast": round(origin_rate),
        "clip": round(clip_rate),
        "usage": round(usage_rate),
    }
    out["targets_per_s"] = {"radius": 5e6, "clip": 1e6}
    out["speedup_vs_one_nlp_solve"] = {
        "radius": round(radius_rate * nlp_s),
        "clip": round(clip_rate * nlp_s),
    }
    if not args.skip_accuracy:
        out["database_vs_nlp"] = {
            b: compare_with_nlp(Envelope.for_rider(RiderBike(braking=b)), args.conditions, seed=2026)
            for b in BRAKING_STRATEGIES
        }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
