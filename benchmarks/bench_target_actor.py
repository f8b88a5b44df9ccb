"""TD3's online actor against its Polyak-averaged target actor: each checkpoint of a TD3
run (and its EvalCallback's best model) ridden deterministically from the start of the
run's evaluation road twice, once as saved and once with the target actor's weights in the
actor (the average TD3 keeps of its actor, τ a gradient step, Fujimoto et al. 2018). A
measure of whether riding the averaged actor would steady TD3's evaluations, which swing
from a ride to a crash between checkpoints 5 k steps apart (docs/BENCHMARK.md).

    python benchmarks/bench_target_actor.py runs/sweep-offpolicy-l218/td3-sac-settings-200k/s*
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def ride(model, env) -> dict:
    """One deterministic ride of ``model`` on ``env`` from its start."""
    obs, _ = env.reset(seed=0)
    terminated = truncated = False
    while not (terminated or truncated):
        action, _ = model.predict(np.asarray(obs, dtype=np.float32), deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
    return {"finished": bool(info["finished"]), "time_s": float(info["t_s"]), "s_m": float(info["s_m"])}


def _label(r: dict) -> str:
    return f"{r['time_s']:8.2f} s" if r["finished"] else f"ends at {r['s_m']:6.0f} m"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", type=Path, nargs="+", help="TD3 run folders (with checkpoints/)")
    args = p.parse_args(argv)
    import torch
    from bench_critic_bias import checkpoints, eval_env

    from baselines.target_actor import riding_target_actor
    from baselines.train import load_agent

    torch.set_num_threads(1)
    totals = {"online": 0, "target": 0, "rides": 0}
    for run in args.runs:
        try:  # the checkpoints and the EvalCallback's pick
            found = [(str(steps), path) for steps, path in checkpoints(run)]
            if (run / "best" / "best_model.zip").is_file():
                found.append(("best", run / "best" / "best_model.zip"))
            agent = load_agent(found[0][1])
        except (OSError, ValueError) as e:  # a missing or malformed meta.json, a zip that is not a model
            print(e, file=sys.stderr)  # (each names the file)
            return 2
        if agent.meta["algo"] != "td3":
            print(f"{run}: a {agent.meta['algo']} run has no target actor", file=sys.stderr)
            return 2
        env, _, road = eval_env(agent.meta)  # its EvalCallback's task
        print(f"{run} (on {road})\n   model      online actor     target actor")
        for i, (steps, path) in enumerate(found):
            model = (agent if i == 0 else load_agent(path)).model  # (the first is loaded above)
            online = ride(model, env)
            with riding_target_actor(model):
                target = ride(model, env)
            if steps == "best" and agent.meta["sb3_kwargs"].get("eval_target_actor"):
                online, target = target, online  # saved with the averaged actor in the actor's slot
            print(f"{steps:>8s}  {_label(online):>15s}  {_label(target):>15s}", flush=True)
            if steps != "best":
                totals["rides"] += 1
                totals["online"] += online["finished"]
                totals["target"] += target["finished"]
    print(f"checkpoints finished: online actor {totals['online']} of {totals['rides']}, "
          f"target actor {totals['target']} of {totals['rides']}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
