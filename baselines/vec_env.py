"""Stable-Baselines3 vectorised envs over the descent env.

:class:`DescentSB3VecEnv` steps N riders together through the env's vector env
(:class:`~descent_env.env.DescentVectorEnv`: the compiled ``advance``/``observe`` of
:class:`~descent_env.env.DescentEnv`, one road or a pool of procedural roads), with SB3's
conventions: a finished rider is reset in the same step, its last observation goes to
``info["terminal_observation"]`` and its episode's return, length and time to
``info["episode"]`` (as SB3's Monitor writes them). :func:`make_vec_env` picks it, or
SB3's DummyVecEnv of monitored DescentEnvs where the vector env does not cover the
options (fresh procedural roads every episode; mass, C_dA or power randomisation).
:class:`SameEpisodes` makes every evaluation of an EvalCallback ride the same episodes.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper

from descent_env.env import DescentEnv, DescentVectorEnv


class DescentSB3VecEnv(VecEnv):
    """N riders (one road or a procedural pool), SB3's VecEnv API, same-step autoreset."""

    def __init__(self, num_envs: int = 8, seed: int | None = None, **env_kwargs: Any) -> None:
        self.core = DescentVectorEnv(num_envs, autoreset_mode="SameStep", **env_kwargs)
        super().__init__(num_envs, self.core.single_observation_space, self.core.single_action_space)
        self._actions = np.zeros((num_envs, 2))
        self._returns = np.zeros(num_envs)
        self._lengths = np.zeros(num_envs, dtype=int)
        self._t0 = time.perf_counter()
        self._seeds = [None if seed is None else seed + i for i in range(num_envs)]

    def reset(self) -> np.ndarray:
        seeds = self._seeds
        obs, _ = self.core.reset(seed=None if seeds[0] is None else list(seeds))
        self._seeds = [None] * self.num_envs
        self._returns[:] = 0.0
        self._lengths[:] = 0
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=float).reshape(self.num_envs, 2)

    def step_wait(self):
        if not np.isfinite(self._actions).all():
            raise ValueError("DescentSB3VecEnv.step: actions must be finite")
        obs, reward, terminated, truncated, info = self.core.step(self._actions)
        done = terminated | truncated
        self._returns += reward
        self._lengths += 1
        last = info.get("final_info", info)  # a finished rider's own last step
        infos: list[dict] = []
        for i in range(self.num_envs):
            src = last if done[i] else info
            infos.append({"t_s": float(src["t_s"][i]), "finished": bool(src["finished"][i]),
                          "clipped": bool(src["clipped"][i])})  # fmt: skip
        for i in np.flatnonzero(done):
            infos[i].update(
                terminal_observation=info["final_obs"][i],
                episode={
                    "r": float(self._returns[i]),
                    "l": int(self._lengths[i]),
                    "t": round(time.perf_counter() - self._t0, 6),
                },
                crashed=bool(last["crashed"][i]),
                stalled=bool(last["stalled"][i]),
            )
            infos[i]["TimeLimit.truncated"] = bool(truncated[i])
            self._returns[i], self._lengths[i] = 0.0, 0
        return obs, reward.astype(np.float32), done, infos

    def close(self) -> None:
        pass

    # the rest of SB3's VecEnv interface: one road, one config for every rider
    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.core.single, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(f"DescentSB3VecEnv: riders share one env; cannot set {attr_name!r}")

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        return [getattr(self.core.single, method_name)(*args, **kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        from stable_baselines3.common.monitor import Monitor

        # the riders' infos carry Monitor's "episode" records (see step_wait)
        return [wrapper_class is Monitor for _ in self._get_indices(indices)]


def make_vec_env(num_envs: int, seed: int | None = None, **env_kwargs: Any) -> VecEnv:
    """The fast batched env where it covers ``env_kwargs`` (a procedural pool too), else
    monitored DescentEnvs."""
    one_road = not env_kwargs.get("procedural") or env_kwargs.get("procedural_pool")
    others = all(env_kwargs.get(k) is None for k in ("mass_range_kg", "cda_range_m2", "power_range_w"))
    if one_road and others:
        return DescentSB3VecEnv(num_envs, seed=seed, **env_kwargs)
    from stable_baselines3.common.monitor import Monitor

    vec = DummyVecEnv([lambda: Monitor(DescentEnv(**env_kwargs)) for _ in range(num_envs)])
    vec.seed(seed)
    return vec


class SameEpisodes(VecEnvWrapper):
    """``venv`` seeded with ``seed`` at every ``reset``: SB3's ``evaluate_policy`` resets
    its env once an evaluation and lets each episode's end reset the next, so every
    evaluation rides the same sequence of episodes (the same fresh procedural roads, the
    same draws), and a run's evaluations compare checkpoints, not roads."""

    def __init__(self, venv: VecEnv, seed: int) -> None:
        super().__init__(venv)
        self.episode_seed = int(seed)

    def reset(self) -> np.ndarray:
        self.venv.seed(self.episode_seed)
        return self.venv.reset()

    def step_wait(self):
        return self.venv.step_wait()
