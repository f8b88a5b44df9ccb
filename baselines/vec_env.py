"""Stable-Baselines3 vectorised envs over the descent env.

:class:`DescentSB3VecEnv` steps N riders on one road together through the env's compiled
array core (the same ``advance``/``observe`` as :class:`~descent_env.env.DescentEnv`), with
SB3's conventions: a finished rider is reset in the same step, its last observation goes
to ``info["terminal_observation"]`` and its episode's return, length and time to
``info["episode"]`` (as SB3's Monitor writes them). :func:`make_vec_env` picks it, or
SB3's DummyVecEnv of monitored DescentEnvs where the vector core does not cover the
options (procedural roads; mass, C_dA or power randomisation).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from descent_env.env import DescentEnv, DescentVectorEnv, advance


class DescentSB3VecEnv(VecEnv):
    """N riders on one road, SB3's VecEnv API, same-step autoreset."""

    def __init__(self, num_envs: int = 8, seed: int | None = None, **env_kwargs: Any) -> None:
        self.core = DescentVectorEnv(num_envs, **env_kwargs)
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
        core, a = self.core, self._actions
        if not np.isfinite(a).all():
            raise ValueError("DescentSB3VecEnv.step: actions must be finite")
        end, max_steps = self._limits()
        out = advance(core.road, core.envelope, core.config, core._s, core._y, a, core._mu, end)
        core._y, core._s = out["y"], out["s"]
        core._steps += 1
        terminated = out["crashed"] | out["stalled"] | out["finished"]
        truncated = ~terminated & (core._steps >= max_steps)
        done = terminated | truncated
        self._returns += out["reward"]
        self._lengths += 1
        obs = core._obs()
        infos: list[dict] = [
            {
                "t_s": float(core._y[i, 3]),
                "finished": bool(out["finished"][i]),
                "clipped": bool(out["clipped"][i]),
            }
            for i in range(self.num_envs)
        ]
        for i in np.flatnonzero(done):
            infos[i].update(
                terminal_observation=obs[i].copy(),
                episode={
                    "r": float(self._returns[i]),
                    "l": int(self._lengths[i]),
                    "t": round(time.perf_counter() - self._t0, 6),
                },
                crashed=bool(out["crashed"][i]),
                stalled=bool(out["stalled"][i]),
            )
            infos[i]["TimeLimit.truncated"] = bool(truncated[i])
            core._reset_one(i)
            self._returns[i], self._lengths[i] = 0.0, 0
        if done.any():
            obs = core._obs()
        return obs, out["reward"].astype(np.float32), done, infos

    def _limits(self) -> tuple[np.ndarray | None, int]:
        """Each rider's finish line (None: the road's end) and step cap."""
        return None, self.core.single.max_steps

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


class PooledRoadsVecEnv(DescentSB3VecEnv):
    """N riders batched on a pool of K procedural roads: the roads joined end to end into one
    (:func:`descent_env.road.concatenate`), each rider on its own road, drawn anew at each
    reset, finishing at that road's end. Same core, same step, one road lookup for all."""

    def __init__(
        self, num_envs: int = 8, seed: int | None = None, pool: int = 256, **env_kwargs: Any
    ) -> None:
        from descent_env.env import _pooled_road
        from descent_env.road import concatenate

        length = float(env_kwargs.get("procedural_length_m", 1500.0))
        kwargs = {k: v for k, v in env_kwargs.items() if k not in ("procedural", "procedural_pool", "road")}
        super().__init__(num_envs, seed=seed, road="l218-like", **kwargs)
        roads = [_pooled_road(k, length) for k in range(pool)]
        joined, self._starts, self._ends = concatenate(roads, f"{pool} procedural roads")
        core = self.core
        core.road = core.single.road = joined
        self._road_of = np.zeros(num_envs, dtype=int)
        self._start = np.zeros(num_envs)
        self._end = np.zeros(num_envs)
        self._max_steps = np.zeros(num_envs, dtype=int)
        core._reset_one = self._reset_one  # the core's resets go through the pool
        core._obs = self._obs

    def _reset_one(self, i: int) -> None:
        core = self.core
        rng = core._rngs[i]
        k = int(rng.integers(len(self._starts)))
        self._road_of[i], self._start[i], self._end[i] = k, self._starts[k], self._ends[k]
        length = self._end[i] - self._start[i]
        start = float(rng.uniform(0, 0.8 * length)) if core.config.random_start else 0.0
        core._s[i] = self._start[i] + start
        core._y[i] = (core.config.n0_m, 0.0, core.config.v0_mps, 0.0)
        core._steps[i] = 0
        self._max_steps[i] = core.config.max_steps or int(4 * length / core.config.ds_m) + 10
        if core.config.mu_range is not None:
            core._mu[i] = float(rng.uniform(*core.config.mu_range))

    def _obs(self) -> np.ndarray:
        from descent_env.env import observe

        core = self.core
        mu = core._mu if core.config.mu_range is not None else None
        rng = core._rngs[0] if core.config.preview_noise > 0 else None
        return observe(core.road, core.envelope, core.config, core.single.preview, core._s, core._y, mu, rng,
                       self._start, self._end)  # fmt: skip

    def _limits(self) -> tuple[np.ndarray, np.ndarray]:
        return self._end, self._max_steps


def make_vec_env(num_envs: int, seed: int | None = None, **env_kwargs: Any) -> VecEnv:
    """The fast batched env where it covers ``env_kwargs`` (a procedural pool too), else
    monitored DescentEnvs."""
    others = all(env_kwargs.get(k) is None for k in ("mass_range_kg", "cda_range_m2", "power_range_w"))
    if env_kwargs.get("procedural") and env_kwargs.get("procedural_pool") and others:
        return PooledRoadsVecEnv(num_envs, seed=seed, pool=int(env_kwargs["procedural_pool"]), **env_kwargs)
    batched = not env_kwargs.get("procedural") and all(
        env_kwargs.get(k) is None for k in ("mass_range_kg", "cda_range_m2", "power_range_w")
    )
    if batched:
        return DescentSB3VecEnv(num_envs, seed=seed, **env_kwargs)
    from stable_baselines3.common.monitor import Monitor

    vec = DummyVecEnv([lambda: Monitor(DescentEnv(**env_kwargs)) for _ in range(num_envs)])
    vec.seed(seed)
    return vec
