"""Tuned defaults per algorithm: plain dicts of Stable-Baselines3 keyword arguments, with
the number of parallel riders and whether VecNormalize wraps the env. Versioned: a saved
model records the version it was trained with (bump it when a value changes).

Choices (the task: ~1,000-2,000 steps an episode, reward −Δt ≈ −0.1 s a step, a crash
costs the distance to go at 2 m/s, i.e. hundreds of seconds):
- γ = 0.995: a horizon of ~200 steps (400 m), the braking distance from top speed and the
  preview, rather than the default 100 steps;
- rewards normalised (VecNormalize) so that the crash penalty does not swamp the
  value function; the observations are already scaled to about ±1 by the env;
- a small initial action noise for PPO (log σ = −1): a random rider crashes in the first
  bend, a calmer one learns to steer sooner.
"""

from __future__ import annotations

VERSION = 1
#: VecNormalize's clip of a scaled reward where a run sets none (SB3's default; a row's
#: ``clip_reward`` replaces it)
CLIP_REWARD = 10.0

ALGOS: dict[str, dict] = {
    "ppo": {
        "n_envs": 16,
        "normalize_reward": True,
        "kwargs": {
            "n_steps": 256,
            "batch_size": 512,
            "n_epochs": 10,
            "gamma": 0.995,
            "gae_lambda": 0.95,
            "learning_rate": 3e-4,
            "clip_range": 0.2,
            "ent_coef": 0.0,
            "policy_kwargs": {"net_arch": [128, 128], "log_std_init": -1.0},
        },
    },
    "sac": {
        "n_envs": 4,
        "normalize_reward": True,
        "kwargs": {
            "learning_rate": 3e-4,
            "buffer_size": 300_000,
            "learning_starts": 5_000,
            "batch_size": 256,
            "gamma": 0.995,
            "tau": 0.005,
            "train_freq": 1,
            "gradient_steps": 1,
            "policy_kwargs": {"net_arch": [256, 256]},
        },
    },
    "td3": {
        "n_envs": 4,
        "normalize_reward": True,
        "kwargs": {
            "learning_rate": 1e-3,
            "buffer_size": 300_000,
            "learning_starts": 5_000,
            "batch_size": 256,
            "gamma": 0.995,
            "train_freq": 1,
            "gradient_steps": 1,
            "policy_kwargs": {"net_arch": [256, 256]},
        },
    },
}


def algo_defaults(name: str) -> dict:
    """The defaults of ``name`` (a copy); an unknown name is a clear error."""
    import copy

    if name not in ALGOS:
        raise ValueError(f"unknown algorithm {name!r}; choose from {', '.join(sorted(ALGOS))}")
    return copy.deepcopy(ALGOS[name])
