"""The README's RL results: trained agents against the OCP optimum.

    python benchmarks/bench_baselines.py --train runs/   # train the agents first (2 cores: ~5 min each)
    python benchmarks/bench_baselines.py --runs runs/    # only evaluate existing runs

Trains (with ``--train``) PPO on l218-like for 2 M steps with seeds 0-19, seed 0 with μ
randomised in [0.5, 0.9], and seed 0 on a pool of 512 procedural roads (5 M steps, random
starts, a dense preview); then prints JSON: each agent's time, gap to the optimum and finish on l218-like
and the seeds' finish rate; on the unseen real roads redebus, sa-calobra and arcalis
(generalisation); at the true μ 0.4-0.9 against the OCP re-solved at that μ, beside the
open- and closed-loop replays of the plan for μ = 0.75 (robustness); and with a GPS survey
of the road as the map (noisy road data, errors 0.5-4 m, three surveys each). Budgets
(steps, wall time) come from each run's meta.json. Runs are trained one after another
with one torch thread each (``OMP_NUM_THREADS=1`` is set here: two busy processes with
torch's default two threads each slow one another down many times over on 2 cores).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from baselines.executor import LocalExecutor  # noqa: E402
from baselines.studies import generalisation_study, robustness_study  # noqa: E402

SEEDS = 20
DENSE_PREVIEW = (0, 2, 4, 6, 8, 10, 12, 15, 18, 21, 25, 30, 35, 40, 50, 60, 70, 80, 100, 120, 150)
POOL = {"procedural": True, "procedural_pool": 512, "random_start": True, "preview_m": DENSE_PREVIEW}
AGENTS = {
    **{f"ppo_s{k}": {"seed": k} for k in range(SEEDS)},
    "ppo_mu_s0": {"seed": 0, "env_kwargs": {"mu_range": (0.5, 0.9)}},
    "ppo_pool_s0": {
        "seed": 0,
        "env_kwargs": POOL,
        "timesteps": 5_000_000,
        "n_envs": 32,
        "eval_road": "redebus",
    },
}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument(
        "--runs", default="runs", help="folder of the runs (ppo_s0 ... ppo_s19, ppo_mu_s0, ppo_pool_s0)"
    )
    p.add_argument("--train", action="store_true", help="train the missing runs first")
    p.add_argument("--timesteps", type=int, default=2_000_000)
    p.add_argument("--out", default="out/bench_baselines")
    p.add_argument("--processes", type=int, default=2)
    args = p.parse_args()
    runs = Path(args.runs)
    if args.train:
        from baselines.train import train

        for name, spec in AGENTS.items():
            if (runs / name / "model.zip").is_file():
                continue
            steps = spec.get("timesteps", args.timesteps)
            train("l218-like", "ppo", steps, spec["seed"], runs / name, env_kwargs=spec.get("env_kwargs", {}),
                  eval_road=spec.get("eval_road", "procedural"), eval_freq_steps=100_000, eval_episodes=2,
                  n_envs=spec.get("n_envs"), progress_bar=False)  # fmt: skip
    trained = {name: f"sb3:{runs / name}" for name in AGENTS if (runs / name / "model.zip").is_file()}
    if not trained:
        raise SystemExit(f"no trained runs under {runs}: run with --train")
    seeds = {k: v for k, v in trained.items() if k.startswith("ppo_s")}
    others = {k: v for k, v in trained.items() if not k.startswith("ppo_s")}
    first = dict(list(seeds.items())[:1])  # ppo_s0 where it exists
    executor = LocalExecutor(args.processes)
    out = Path(args.out)
    budgets = {name: json.loads((runs / name / "meta.json").read_text()) for name in trained}
    l218 = generalisation_study(
        {"heuristic": "heuristic", "ocp replay": "ocp", **seeds, **others}, ("l218-like",), executor=executor,
        out=out / "l218",
    )  # fmt: skip
    seed_rows = [r for r in l218 if r["controller"] in seeds]
    result = {
        "budgets": {
            k: {
                "timesteps": m["timesteps"],
                "train_wall_s": m.get("train_wall_s"),
                "env_kwargs": m["env_kwargs"],
            }
            for k, m in budgets.items()
        },
        "l218-like": l218,
        "l218-like seeds": {
            "seeds": len(seed_rows),
            "finish_rate": sum(r["finish_rate"] for r in seed_rows) / max(len(seed_rows), 1),
            "gaps_pct": sorted(round(r["gap_pct"], 2) for r in seed_rows if r.get("gap_pct") is not None),
            "within_3_pct": sum(1 for r in seed_rows if r.get("gap_pct") is not None and r["gap_pct"] <= 3.0),
        },
        "unseen real roads": generalisation_study(
            {"heuristic": "heuristic", **first, **others},
            ("redebus", "sa-calobra", "arcalis"),
            executor=executor,
            out=out / "unseen",
        ),  # fmt: skip
        "robustness": robustness_study(
            "l218-like",
            {
                "ocp open loop": "ocp-open",
                "ocp closed loop": "ocp",
                "ocp re-solved": "ocp-resolve",
                **first,
                **{k: v for k, v in others.items() if k == "ppo_mu_s0"},
            },
            mus=(0.4, 0.5, 0.6, 0.7, 0.75, 0.8, 0.9),
            executor=executor,
            out=out / "robustness",
        ),  # fmt: skip
        "noisy road data": {
            noise: robustness_study(
                "l218-like",
                {"ocp closed loop": "ocp", "ocp open loop": "ocp-open", "heuristic": "heuristic", **first},
                mus=(0.75,),
                survey_noise_m=noise,
                survey_seeds=(0, 1, 2),
                executor=executor,
                out=out / f"survey_{noise:g}m",
            )  # fmt: skip
            for noise in (0.5, 1.0, 2.0, 4.0)
        },
    }
    print(json.dumps(result, indent=2, default=str))


if __name__ == "__main__":
    main()
