"""SB3 as its users write it: ``make_vec_env`` + ``VecNormalize`` + ``EvalCallback`` on a
descent env, then the benchmark score of the trained policy.

    python examples/sb3_vecnormalize.py --timesteps 200000 --evaluate
"""

from __future__ import annotations

import argparse
import tempfile

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

import descent_env  # noqa: F401  (registers the ids)


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env-id", default="descent_env/Descent-v0")
    p.add_argument("--timesteps", type=int, default=200_000)
    p.add_argument("--n-envs", type=int, default=4)
    p.add_argument("--eval-freq", type=int, default=5_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--evaluate", action="store_true", help="score the policy on the benchmark's test split")
    args = p.parse_args(argv)

    env = VecNormalize(make_vec_env(args.env_id, n_envs=args.n_envs, seed=args.seed), gamma=0.995)
    eval_env = VecNormalize(make_vec_env(args.env_id, n_envs=1, seed=args.seed + 100), training=False,
                            norm_reward=False)  # fmt: skip
    eval_env.obs_rms = env.obs_rms  # the evaluation sees the training's normalisation
    with tempfile.TemporaryDirectory() as logs:
        callback = EvalCallback(eval_env, eval_freq=max(1, args.eval_freq // args.n_envs), n_eval_episodes=1,
                                log_path=logs, best_model_save_path=None, verbose=0)  # fmt: skip
        model = PPO("MlpPolicy", env, n_steps=512, batch_size=256, gamma=0.995, seed=args.seed, verbose=0)
        model.learn(args.timesteps, callback=callback)
    out = {"timesteps": model.num_timesteps, "best_mean_reward": float(callback.best_mean_reward)}
    if args.evaluate:
        from descent_env.bench import evaluate

        def policy(obs: np.ndarray) -> np.ndarray:
            return model.predict(env.normalize_obs(obs[None]), deterministic=True)[0][0]

        out["benchmark"] = evaluate(policy, split="test")
    print(out)
    return out


if __name__ == "__main__":
    main()
