"""The README's RL results: trained agents against the OCP optimum.

    python benchmarks/bench_baselines.py --train --runs runs/   # train the missing agents first (~5 min each)
    python benchmarks/bench_baselines.py --runs runs/    # only evaluate existing runs

Trains (with ``--train``) PPO on l218-like for 2 M steps with seeds 0-19, the same 20
seeds with the speed preview, seed 0 with μ randomised in [0.5, 0.9], seed 0 on a pool of
512 procedural roads (5 M steps, random starts, a dense preview: agent A), and seed 0 on
512 procedural roads as tight, narrow and kinked as the real ones (5 M steps, the speed
preview, a finer heading scale, a linear learning-rate schedule: agent B), and seeds 0
and 1 on the same roads with the line preview instead of the speed preview (agent C),
seeds 0-2 of residual PPO over the line planner on them (agent D), and seeds 0-2 of D with
μ drawn from [0.65, 0.85] per episode (Dμ).
Then selects each run's best checkpoint (``descent select``: on l218-like for the
l218-like runs; on 20 held-out procedural roads and l218-like for the pool runs, which must
not see the real roads) and prints JSON: each agent's time, gap to the optimum and finish
on l218-like, final and selected model, and each group of seeds' finish rate, beside the
planners without learning (heuristic, line); on the unseen real roads redebus, sa-calobra and arcalis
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
from baselines.select import procedural_task, road_task, select_checkpoint  # noqa: E402
from baselines.studies import generalisation_study, robustness_study  # noqa: E402

SEEDS = 20
DENSE_PREVIEW = (0, 2, 4, 6, 8, 10, 12, 15, 18, 21, 25, 30, 35, 40, 50, 60, 70, 80, 100, 120, 150)
POOL = {"procedural": True, "procedural_pool": 512, "random_start": True, "preview_m": DENSE_PREVIEW}
REAL_LIKE_ROADS = {  # procedural roads with the real roads' hairpins, lanes, slopes, kinks
    "procedural_radius_m": (4.0, 150.0),
    "procedural_width_m": (3.0, 7.0),
    "procedural_grade": (-0.07, 0.14),
    "procedural_straight_m": (3.0, 300.0),
    "procedural_angle_deg": (5.0, 180.0),
}
REAL_LIKE_POOL = {**POOL, **REAL_LIKE_ROADS, "speed_preview": True, "heading_scale_rad": 0.1}  # agent B
LINE_POOL = {**POOL, **REAL_LIKE_ROADS, "line_preview": True, "heading_scale_rad": 0.1}  # agent C
RESIDUAL_POOL = {**LINE_POOL, "residual_line_scale": 0.25}  # agent D: residual PPO over the line planner
MU_RESIDUAL_POOL = {**RESIDUAL_POOL, "mu_range": (0.65, 0.85)}  # agent Dμ
POOL_RUN = {
    "timesteps": 5_000_000,
    "n_envs": 32,
    "eval_road": "l218-like",
    "eval_freq_steps": 250_000,
    "eval_episodes": 1,
    "overrides": {"learning_rate": "lin_3e-4"},
}
AGENTS = {
    **{f"ppo_s{k}": {"seed": k} for k in range(SEEDS)},
    **{f"ppo_sp_s{k}": {"seed": k, "env_kwargs": {"speed_preview": True}} for k in range(SEEDS)},
    "ppo_mu_s0": {"seed": 0, "env_kwargs": {"mu_range": (0.5, 0.9)}},
    "ppo_pool_s0": {
        "seed": 0,
        "env_kwargs": POOL,
        "timesteps": 5_000_000,
        "n_envs": 32,
        "eval_road": "redebus",
    },
    "ppo_poolb_s0": {"seed": 0, "env_kwargs": REAL_LIKE_POOL, **POOL_RUN},
    **{f"ppo_poolc_s{k}": {"seed": k, "env_kwargs": LINE_POOL, **POOL_RUN} for k in range(2)},
    **{f"ppo_poold_s{k}": {"seed": k, "env_kwargs": RESIDUAL_POOL, **POOL_RUN} for k in range(3)},
    **{f"ppo_poold_mu_s{k}": {"seed": k, "env_kwargs": MU_RESIDUAL_POOL, **POOL_RUN} for k in range(3)},
}
PLANNERS = {"heuristic": "heuristic", "line": "line"}  # no learning, no optimal control
TRAIN_DEFAULTS = {"eval_road": "procedural", "eval_freq_steps": 100_000, "eval_episodes": 2}
REAL_ROADS = ("redebus", "sa-calobra", "arcalis")
SELECTION_ROADS = 20  # held-out procedural roads for a pool run's checkpoint selection


def selection_tasks(run: Path) -> list[dict]:
    """What a run's checkpoints are selected on: its training road; for a pool run, which
    must not see the real roads it is evaluated on, held-out procedural roads of its pool's
    distribution and the synthetic l218-like."""
    trained = json.loads((run / "meta.json").read_text())["env_kwargs"]
    if trained.get("procedural"):
        return [procedural_task(run, SELECTION_ROADS), road_task(run, "l218-like")]
    return [road_task(run, trained["road"])]


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--runs", default="runs", help=f"folder of the runs ({', '.join(AGENTS)})")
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
            spec = TRAIN_DEFAULTS | {"timesteps": args.timesteps} | spec
            steps, seed = spec.pop("timesteps"), spec.pop("seed")
            train("l218-like", "ppo", steps, seed, runs / name, progress_bar=False, **spec)
    trained = {name: f"sb3:{runs / name}" for name in AGENTS if (runs / name / "model.zip").is_file()}
    if not trained:
        raise SystemExit(f"no trained runs under {runs}: run with --train")
    executor = LocalExecutor(args.processes)
    for name in trained:  # checkpoint selection (descent select), once per run
        run = runs / name
        if not (run / "selected" / "model.zip").is_file():
            select_checkpoint(run, selection_tasks(run), executor)
    selected = {f"{name} selected": f"sb3:{runs / name / 'selected'}" for name in trained}
    groups = {
        g: {k: v for k, v in trained.items() if k.startswith(f"{g}_s") and k[len(g) + 2 :].isdigit()}
        for g in ("ppo", "ppo_sp")
    }
    groups |= {
        f"{g} selected": {f"{k} selected": selected[f"{k} selected"] for k in groups[g]} for g in list(groups)
    }
    seeds = {k: v for group in groups.values() for k, v in group.items()}
    others = {k: v for k, v in trained.items() if k not in seeds}
    first = {k: v for k, v in trained.items() if k in ("ppo_s0", "ppo_sp_s0")}
    out = Path(args.out)
    budgets = {name: json.loads((runs / name / "meta.json").read_text()) for name in trained}
    l218 = generalisation_study(
        {**PLANNERS, "ocp replay": "ocp", **seeds, **others}, ("l218-like",), executor=executor,
        out=out / "l218",
    )  # fmt: skip

    def seed_summary(group: dict[str, str]) -> dict:
        rows = [r for r in l218 if r["controller"] in group]
        gaps = [r["gap_pct"] for r in rows if r.get("gap_pct") is not None]
        return {
            "seeds": len(rows),
            "finish_rate": sum(r["finish_rate"] for r in rows) / max(len(rows), 1),
            "gaps_pct": sorted(round(g, 2) for g in gaps),
            "within_3_pct": sum(1 for g in gaps if g <= 3.0),
        }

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
        "l218-like seeds": {g: seed_summary(group) for g, group in groups.items() if group},
        "unseen real roads": generalisation_study(
            {**PLANNERS, **first, **others, **{k: v for k, v in selected.items() if "pool" in k}},
            REAL_ROADS,
            executor=executor,
            out=out / "unseen",
        ),
        "robustness": robustness_study(
            "l218-like",
            {
                "ocp open loop": "ocp-open",
                "ocp closed loop": "ocp",
                "ocp re-solved": "ocp-resolve",
                "line": "line",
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
                {"ocp closed loop": "ocp", "ocp open loop": "ocp-open", **PLANNERS, **first},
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
