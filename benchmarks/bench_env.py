"""Env stepping speed, as JSON: DescentEnv steps/s beside CartPole-v1 in the same run.

    python benchmarks/bench_env.py [--steps 20000]

Targets (issue 5): >= 20,000 scalar steps/s; the native vector env at N = 1,024 >= 1e6
rider-steps/s.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

import descent_env  # noqa: F401  (registers the ids)


def steps_per_s(env: gym.Env, n: int, action) -> float:
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(n):
        _, _, term, trunc, _ = env.step(action())
        if term or trunc:
            env.reset()
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=20_000)
    args = ap.parse_args()
    cart = gym.make("CartPole-v1").unwrapped
    descent = gym.make("descent_env/Descent-v0").unwrapped
    a = np.array([0.05, 0.0], dtype=np.float32)
    d_rate = steps_per_s(descent, args.steps, lambda: a)
    c_rate = steps_per_s(cart, args.steps, lambda: 0)
    vec = gym.make_vec("descent_env/Descent-v0", num_envs=1024, vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    acts = np.tile(a, (1024, 1))
    t0 = time.perf_counter()
    n_vec = max(args.steps // 200, 20)
    for _ in range(n_vec):
        vec.step(acts)
    v_rate = 1024 * n_vec / (time.perf_counter() - t0)
    print(json.dumps({
        "descent_steps_per_s": round(d_rate), "cartpole_steps_per_s": round(c_rate),
        "ratio_to_cartpole": round(d_rate / c_rate, 4), "target_steps_per_s": 20_000,
        "vector_1024_rider_steps_per_s": round(v_rate), "vector_target": 1_000_000,
    }, indent=2))  # fmt: skip


if __name__ == "__main__":
    main()
