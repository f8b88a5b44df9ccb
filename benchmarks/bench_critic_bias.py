"""What an off-policy run's critic believes along its own ride: for each checkpoint of a
SAC or TD3 run, the deterministic ride from the start of the run's evaluation road, the
discounted return still to come at every step (G_t = Σ γ^k r_{t+k}, the env's rewards in
seconds, no bootstrap at a termination) and the critics' value of the action taken there
(min over the critics, Q(s_t, a_t), as the algorithms' targets take it).

A critic that has learnt the time still to go rises with G along the ride (G climbs to 0
at the finish): the printed correlation of Q with G is near +1. Its units are the rewards'
(seconds with ``normalize_reward = false``; divided by VecNormalize's running return
scale otherwise, a scale the run does not store unless it trained on a fixed one,
``reward_scale_s``; hence the correlation, which needs none).
SAC's soft Q also holds the entropy bonus still to come; TD3's holds none. Positive values
are overestimation for TD3 (every reward is negative). Also what the actor asks along that
ride: the share of steps whose lateral action is saturated (|a_y| ≥ 0.98 of its scale) and
the share the envelope clipped.

    python benchmarks/bench_critic_bias.py runs/sweep-offpolicy-l218/sac-tuned-300k/s1 \
        runs/sweep-offpolicy-l218/td3-tuned/s0
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def ride_values(model, env, gamma: float) -> dict:
    """One deterministic ride of ``model`` on ``env`` from its start: the critics' value of
    each step's action against the discounted return that followed it."""
    import torch

    obs, _ = env.reset(seed=0)
    observations, actions, rewards, clipped = [], [], [], []
    terminated = truncated = False
    while not (terminated or truncated):
        action, _ = model.predict(np.asarray(obs, dtype=np.float32), deterministic=True)
        observations.append(np.asarray(obs, dtype=np.float32))
        # the action space is Box(-1, 1): the critics' own scale, no rescaling
        actions.append(np.asarray(action, dtype=np.float32))
        obs, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
        clipped.append(info["clipped"])
    returns = np.zeros(len(rewards))
    to_come = 0.0 if terminated else float("nan")  # a truncated ride's tail is unknown
    for t in range(len(rewards) - 1, -1, -1):
        to_come = rewards[t] + gamma * to_come
        returns[t] = to_come
    actions = np.array(actions)
    with torch.no_grad():
        q = torch.cat(model.critic(torch.as_tensor(np.array(observations)), torch.as_tensor(actions)), 1)
    q_min = q.min(dim=1).values.numpy()
    return {"time_s": float(info["t_s"]), "finished": bool(info["finished"]),
            "q0": float(q_min[0]), "g0": float(returns[0]),
            "corr": float(np.corrcoef(q_min, returns)[0, 1]) if np.isfinite(returns).all() else float("nan"),
            "q_min": float(q_min.min()), "q_max": float(q_min.max()),
            "ay_saturated": float(np.mean(np.abs(actions[:, 1]) >= 0.98)),
            "clipped": float(np.mean(clipped))}  # fmt: skip


def return_scale(model, env_kwargs: dict, gamma: float, clip: float, vector_steps: int) -> dict:
    """VecNormalize's return scale (the running std of the discounted return that divides
    the rewards) as ``model``'s stochastic policy builds it from random starts, 4 riders,
    and a riding step's mean reward in seconds (a run does not store its own scale)."""
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecNormalize

    from baselines.vec_env import make_vec_env

    set_random_seed(0)  # the policy's sampled actions: the same scale from one call to the next
    vec = VecNormalize(make_vec_env(4, seed=0, **{**env_kwargs, "random_start": True}),
                       norm_obs=False, norm_reward=True, gamma=gamma, clip_reward=clip)  # fmt: skip
    obs, steps = vec.reset(), []
    for _ in range(vector_steps):
        action, _ = model.predict(obs, deterministic=False)
        obs, _, _, _ = vec.step(action)
        raw = vec.get_original_reward()
        steps.extend(raw[raw > -5.0])  # a riding step's reward (−Δt, shaped where trained so), not a crash's
    scale = float(np.sqrt(vec.ret_rms.var + vec.epsilon))
    return {"scale_s": scale, "step_s": float(np.mean(steps))}


def checkpoints(run: Path) -> list[tuple[int, Path]]:
    """(steps, path) of each checkpoint of ``run`` (not its final model.zip, the last
    checkpoint's twin); a ``FileNotFoundError`` naming the folder when it has none."""
    from baselines.select import run_models

    found = [(steps, path) for steps, path in run_models(run) if path.parent.name == "checkpoints"]
    if not found:
        raise FileNotFoundError(f"{run}: no checkpoints/model_*_steps.zip")
    return found


def eval_env(meta: dict):
    """The run's evaluation task as its EvalCallback rode it (baselines.train), on the
    rewards its critics learned (shaped where the run's were: qss_shaping kept): the env,
    the run's env options and the road."""
    from baselines.train import env_kwargs_from_json, named_road_kwargs
    from descent_env.env import DescentEnv

    env_kwargs = env_kwargs_from_json(meta["env_kwargs"])
    road = meta.get("eval_road")
    if road in (None, "procedural"):  # a run evaluated on random roads: its training road
        road = env_kwargs["road"]
    return DescentEnv(**named_road_kwargs(env_kwargs, road)), env_kwargs, road


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", type=Path, nargs="+", help="SAC or TD3 run folders (with checkpoints/)")
    p.add_argument("--scale-steps", type=int, default=4000, help="vector steps to measure the return scale")
    args = p.parse_args(argv)
    import torch

    from baselines.hyperparams import CLIP_REWARD
    from baselines.train import load_agent

    if args.scale_steps < 1:
        print(f"--scale-steps: at least 1, got {args.scale_steps}", file=sys.stderr)
        return 2
    torch.set_num_threads(1)
    for run in args.runs:
        try:
            found = checkpoints(run)
            agent = load_agent(found[0][1])
        except (OSError, ValueError) as e:  # a missing or malformed meta.json, a zip that is not a model
            print(e, file=sys.stderr)  # (each names the file)
            return 2
        if agent.meta["algo"] not in ("sac", "td3"):
            print(f"{run}: a {agent.meta['algo']} run has no Q critic", file=sys.stderr)
            return 2
        gamma = float(agent.meta["sb3_kwargs"].get("gamma", 0.99))
        normalized = agent.meta["sb3_kwargs"].get("normalize_reward", True)
        env, env_kwargs, _ = eval_env(agent.meta)
        units = "VecNormalize-scaled" if normalized else "in s"
        print(f"{run} ({agent.meta['algo']}, γ {gamma}, rewards {units})")
        print(
            "   steps   ride s  finished  Q(s0,a0)   G0 (s)   min Q   max Q   corr(Q, G)  |a_y|≥.98 clipped"
        )
        for i, (steps, path) in enumerate(found):
            model = (agent if i == 0 else load_agent(path)).model
            r = ride_values(model, env, gamma)
            print(f"{steps:8d} {r['time_s']:8.2f}  {str(r['finished']):8s} {r['q0']:9.2f} {r['g0']:8.2f} "
                  f"{r['q_min']:7.2f} {r['q_max']:7.2f}   {r['corr']:+.2f}      {r['ay_saturated']:5.2f}    "
                  f"{r['clipped']:5.2f}", flush=True)  # fmt: skip
        if normalized:
            clip = float(agent.meta["sb3_kwargs"].get("clip_reward", CLIP_REWARD))
            scaled = return_scale(model, env_kwargs, gamma, clip, args.scale_steps)
            fixed = agent.meta["sb3_kwargs"].get("reward_scale_s")
            trained = "" if fixed is None else f" (the run trained on a fixed scale of {fixed:g} s)"
            print(f"VecNormalize's return scale under the last checkpoint's policy: {scaled['scale_s']:.1f} s"
                  + trained)  # fmt: skip
            step = scaled["step_s"] / (fixed or scaled["scale_s"])  # over the scale the critics learned on
            print(
                f"a riding step's reward in the critic's units {step:.4f} (a crash's: clipped at -{clip:g})"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
