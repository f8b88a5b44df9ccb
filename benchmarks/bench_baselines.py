"""The README's RL results: trained agents against the OCP optimum.

    python benchmarks/bench_baselines.py --train runs/   # train the agents first (~11 min each, 2 cores)
    python benchmarks/bench_baselines.py --runs runs/    # only evaluate existing runs

Trains (with ``--train``) PPO on l218-like for 2 M steps with seeds 0 and 1, and seed 0 with μ
randomised in [0.5, 0.9]; then prints JSON: each agent's time, gap to the optimum and finish
on l218-like; on the unseen real roads redebus and sa-calobra (generalisation); and at the
true μ 0.4-0.9 against the OCP re-solved at that μ, beside the open- and closed-loop
replays of the plan for μ = 0.75 (robustness). Budgets (steps, wall time) come from each
run's meta.json.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from baselines.executor import LocalExecutor
from baselines.studies import generalisation_study, robustness_study

AGENTS = {"ppo_s0": {"seed": 0}, "ppo_s1": {"seed": 1}, "ppo_mu_s0": {"seed": 0, "mu_range": (0.5, 0.9)}}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--runs", default="runs", help="folder of the runs (ppo_s0, ppo_s1, ppo_mu_s0)")
    p.add_argument("--train", action="store_true", help="train the runs first")
    p.add_argument("--timesteps", type=int, default=2_000_000)
    p.add_argument("--out", default="out/bench_baselines")
    p.add_argument("--processes", type=int, default=2)
    args = p.parse_args()
    runs = Path(args.runs)
    if args.train:
        from baselines.train import train

        for name, spec in AGENTS.items():
            env_kwargs = {"mu_range": spec["mu_range"]} if "mu_range" in spec else {}
            train("l218-like", "ppo", args.timesteps, spec["seed"], runs / name, env_kwargs=env_kwargs,
                  eval_freq_steps=200_000, eval_episodes=2, progress_bar=False)  # fmt: skip
    agents = {name: f"sb3:{runs / name}" for name in AGENTS if (runs / name / "model.zip").is_file()}
    if not agents:
        raise SystemExit(f"no trained runs under {runs}: run with --train")
    budgets = {name: json.loads((runs / name / "meta.json").read_text()) for name in agents}
    executor = LocalExecutor(args.processes)
    out = Path(args.out)
    result = {
        "budgets": {
            k: {
                "timesteps": m["timesteps"],
                "train_wall_s": m.get("train_wall_s"),
                "env_kwargs": m["env_kwargs"],
            }
            for k, m in budgets.items()
        },
        "l218-like": generalisation_study(
            {"heuristic": "heuristic", "ocp replay": "ocp", **agents},
            ("l218-like",),
            executor=executor,
            out=out / "l218",
        ),  # fmt: skip
        "unseen real roads": generalisation_study(
            {"heuristic": "heuristic", **agents},
            ("redebus", "sa-calobra"),
            executor=executor,
            out=out / "unseen",
        ),
        "robustness": robustness_study(
            "l218-like",
            {"ocp open loop": "ocp-open", "ocp closed loop": "ocp", "ocp re-solved": "ocp-resolve", **agents},
            mus=(0.4, 0.5, 0.6, 0.7, 0.75, 0.8, 0.9),
            executor=executor,
            out=out / "robustness",
        ),
    }
    print(json.dumps(result, indent=2, default=str))


if __name__ == "__main__":
    main()
