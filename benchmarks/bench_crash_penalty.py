"""What ``crash_penalty_scale`` does to learning under reward normalisation: PPO (SB3) with
``VecNormalize`` (its default reward clip at ±10, as SB3 users and RL Zoo train) on
l218-like, the crash penalty at each scale, the same seeds; every ``--eval-steps`` one
deterministic episode on the plain env (scale 1) records how far the rider got and its time.

    python benchmarks/bench_crash_penalty.py [--scales 1 0.01] [--seeds 0] [--timesteps 1000000] [--out DIR]

Prints, per run, the progress (share of the road ridden) and the time of each evaluation,
and the first step at which the rider finished; writes DIR/crash_penalty.json and .png.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.vec_env import VecNormalize  # noqa: E402

import descent_env  # noqa: E402, F401  (registers the ids)
from descent_env.env import DescentEnv  # noqa: E402
from descent_env.files import write_atomic  # noqa: E402


class RideEvaluation(BaseCallback):
    """Every ``every`` steps, one deterministic ride on the plain env (no scaling)."""

    def __init__(self, every: int, env_kwargs: dict) -> None:
        super().__init__()
        self.every, self.rows, self._next = every, [], every
        self.env = DescentEnv(**env_kwargs)

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._next += self.every
            self.rows.append({"steps": int(self.num_timesteps), **self.ride()})
        return True

    def ride(self) -> dict:
        vec = self.model.get_env()
        obs, _ = self.env.reset(seed=0)
        while True:
            action = self.model.predict(vec.normalize_obs(obs[None]), deterministic=True)[0][0]
            obs, _, terminated, truncated, info = self.env.step(action)
            if terminated or truncated:
                return {"finished": bool(info["finished"]), "time_s": float(info["t_s"]),
                        "progress": float(info["s_m"] / self.env.road.length_m)}  # fmt: skip


def train(scale: float, seed: int, timesteps: int, eval_steps: int, road: str) -> dict:
    kwargs = {"road": road, "crash_penalty_scale": scale}
    env = VecNormalize(
        make_vec_env("descent_env/Descent-v0", n_envs=8, seed=seed, env_kwargs=kwargs), gamma=0.995
    )  # fmt: skip (clip_reward=10, SB3's default)
    callback = RideEvaluation(eval_steps, {"road": road})
    model = PPO("MlpPolicy", env, n_steps=512, batch_size=256, gamma=0.995, seed=seed, verbose=0)
    t0 = time.perf_counter()
    model.learn(timesteps, callback=callback)
    first = next((r["steps"] for r in callback.rows if r["finished"]), None)
    return {"scale": scale, "seed": seed, "timesteps": timesteps, "wall_s": time.perf_counter() - t0,
            "first_finish_steps": first, "evaluations": callback.rows}  # fmt: skip


def plot(runs: list[dict], path: Path) -> None:
    from descent_env.figures import pyplot, save_figure

    fig, ax = pyplot().subplots(figsize=(7, 4))
    for r in runs:
        steps = [e["steps"] for e in r["evaluations"]]
        ax.plot(steps, [e["progress"] for e in r["evaluations"]], marker="o", ms=3,
                label=f"crash_penalty_scale {r['scale']:g}, seed {r['seed']}")  # fmt: skip
    ax.set_xlabel("training steps")
    ax.set_ylabel("share of l218-like ridden (1 = finished)")
    ax.set_ylim(0, 1.05)
    ax.legend()
    save_figure(fig, path)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scales", type=float, nargs="+", default=[1.0, 0.01])
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--timesteps", type=int, default=1_000_000)
    p.add_argument("--eval-steps", type=int, default=50_000)
    p.add_argument("--road", default="l218-like")
    p.add_argument("--out", type=Path)
    args = p.parse_args(argv)
    runs = []
    for seed in args.seeds:
        for scale in args.scales:
            r = train(scale, seed, args.timesteps, args.eval_steps, args.road)
            runs.append(r)
            ended = [f"{e['progress']:.2f}" + ("✓" if e["finished"] else "") for e in r["evaluations"]]
            best = min((e["time_s"] for e in r["evaluations"] if e["finished"]), default=None)
            print(f"scale {scale:g} seed {seed}: first finish at {r['first_finish_steps']} steps, best time "
                  f"{best if best is None else round(best, 2)} s, {r['wall_s']:.0f} s; progress "
                  f"{' '.join(ended)}", flush=True)  # fmt: skip
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        write_atomic(args.out / "crash_penalty.json", json.dumps(runs, indent=2))
        plot(runs, args.out / "crash_penalty.png")
    print(json.dumps([{k: v for k, v in r.items() if k != "evaluations"} for r in runs]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
