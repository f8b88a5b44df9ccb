"""N riders of the descent stepped together: the Gymnasium vector env."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from descent_env.env import episodes
from descent_env.env.config import preview_channels, step_cap
from descent_env.env.core import (
    INFO_KEYS,
    _per_cell,
    _with_base,
    advance,
    extra_channels,
    info_arrays,
    observe,
    qss_time,
    residual_plan,
)
from descent_env.env.scalar import DescentEnv
from descent_env.road.ribbon import Road


class DescentVectorEnv(gym.vector.VectorEnv):
    """N riders stepped together: the same array core as :class:`DescentEnv` (``advance``,
    ``observe``), so each sub-env equals a DescentEnv seeded with ``seed + i``. All ride
    one road, or with ``procedural=True, procedural_pool=K`` each its own road of the pool
    (drawn at each reset as DescentEnv draws it): the K roads joined end to end into one
    ribbon (:func:`descent_env.road.concatenate`), every rider with its own start and finish
    line, so one road lookup serves all. Autoreset mode NEXT_STEP (Gymnasium's default): the
    step after an episode ends resets that rider, returns its first observation with reward
    0, and ignores its action; SAME_STEP (``autoreset_mode="SameStep"``): the step that ends
    an episode resets the rider at once, returns the next episode's first observation, and
    puts the last one in ``info["final_obs"]`` and its info in ``info["final_info"]`` (as
    gymnasium's sync vector env does). Randomised μ is per rider; mass, C_dA and power ranges are
    not supported here yet. ``info["s_m"]`` is along the joined road for a pool.
    ``render_mode="rgb_array"``: ``render()`` returns a tuple of each rider's frame, the
    scalar env's plan view of its own road and trail (as gymnasium's sync vector env
    returns its sub-envs' frames: ``gymnasium.wrappers.vector.RecordVideo`` tiles them),
    ``metadata["render_fps"]`` the scalar env's."""

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array"]}

    def __init__(self, num_envs: int = 8, autoreset_mode: gym.vector.AutoresetMode | str = "NextStep",
                 render_mode: str | None = None, **kwargs: Any) -> None:  # fmt: skip
        self.autoreset_mode = gym.vector.AutoresetMode(autoreset_mode)
        if self.autoreset_mode == gym.vector.AutoresetMode.DISABLED:
            raise ValueError("DescentVectorEnv: autoreset_mode must be NextStep or SameStep")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(
                f"DescentVectorEnv: render_mode {render_mode!r}; choose from {self.metadata['render_modes']}"
            )
        self.render_mode = render_mode
        self.single = DescentEnv(render_mode=render_mode, **kwargs)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode,
                         "render_fps": self.single.metadata["render_fps"]}  # fmt: skip
        cfg = self.single.config
        if cfg.procedural and not cfg.procedural_pool:
            raise ValueError(
                "DescentVectorEnv: fresh procedural roads every episode need DescentEnv; "
                "batch a pool of them with procedural_pool=K"
            )
        if any(r is not None for r in (cfg.mass_range_kg, cfg.cda_range_m2, cfg.power_range_w)):
            raise ValueError(
                "DescentVectorEnv: only mu_range is randomised per rider; use DescentEnv for the others"
            )
        self.num_envs = n = int(num_envs)
        self.config, self.envelope = cfg, self.single.envelope
        if cfg.procedural:
            from descent_env.road.ribbon import concatenate

            roads = [episodes.procedural(k, cfg, pooled=True) for k in range(cfg.procedural_pool)]
            self._pool_roads = roads = roads + self.single._named_pool
            self.road, self._starts, self._ends = concatenate(roads, f"{len(roads)} pooled roads")
            maps = [episodes.pool_map(r, k, cfg) for k, r in enumerate(roads)]  # as DescentEnv's
            self.map_road = self.road
            if any(m is not r for m, r in zip(maps, roads, strict=True)):
                self.map_road = concatenate(maps, f"the maps of {len(roads)} pooled roads")[0]
                if self.map_road.n_points != self.road.n_points:  # the preview reads it on the road's grid
                    raise RuntimeError("DescentVectorEnv: the pool's maps are not on its roads' grid")
            base = self.single.base_envelope
            self._extra = (  # each map's own channels and plan, on its road's stretch of the joined grid
                _per_cell(self._joined(maps, lambda r: extra_channels(r, base, cfg)))
                if preview_channels(cfg) > 5 else None
            )  # fmt: skip
            plan = (lambda r: residual_plan(r, base, cfg)[1]) if cfg.residual_line_scale > 0 else None
            self._plan = self._joined(maps, plan) if plan else None
            self._potential = (  # each road's own quasi-steady time (not the joined road's profile)
                self._joined(roads, lambda r: qss_time(r, base, cfg.gg_margin_mps2)[:, None])[:, 0]
                if cfg.qss_shaping else None
            )  # fmt: skip
        else:
            self.road, self.map_road = self.single.road, self.single.map_road
            self._starts, self._ends = np.zeros(1), np.array([self.road.length_m])
            self._extra, self._plan = self.single._extra_table(), self.single._plan_table()
            base = self.single.base_envelope
            self._potential = qss_time(self.road, base, cfg.gg_margin_mps2) if cfg.qss_shaping else None
        self.single_observation_space = self.single.observation_space
        self.single_action_space = self.single.action_space
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, n)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, n)
        self._rngs = [np.random.default_rng() for _ in range(n)]
        self._s = np.zeros(n)
        self._y = np.zeros((n, 4))
        self._mu = np.full(n, cfg.rider.mu)
        self._start, self._end = np.zeros(n), np.full(n, self._ends[0])  # each rider's own road
        self._max_steps = np.full(n, self.single.max_steps)
        self._steps = np.zeros(n, dtype=int)
        self._done = np.zeros(n, dtype=bool)
        self._road_of = np.zeros(n, dtype=int)  # each rider's pool road (0 on one road)
        self._trails: list[list[np.ndarray]] = [[] for _ in range(n)]
        self._views: dict[int, Any] = {}  # a plan view per road drawn (rgb_array)

    def _joined(self, roads: list[Road], values) -> np.ndarray:
        """``values(road)`` (nodes, C) of each pool road, on its stretch of the joined grid."""
        joined, parts = self.road.s_m, []
        for r, a, b in zip(roads, self._starts, self._ends, strict=True):
            local = joined[np.searchsorted(joined, a - 1e-9) : np.searchsorted(joined, b + 1e-9)] - a
            parts.append(np.column_stack([np.interp(r.s_m[0] + local, r.s_m, c) for c in values(r).T]))
        return np.concatenate(parts)

    def _reset_one(self, i: int) -> None:
        cfg, rng = self.config, self._rngs[i]
        if cfg.procedural:  # the pool's road this rider draws, as DescentEnv.reset draws it
            k = episodes.draw_pool_road(rng, cfg, self.single._named_pool)
            self._road_of[i] = k
            self._start[i], self._end[i] = self._starts[k], self._ends[k]
            self._max_steps[i] = step_cap(cfg, self._end[i] - self._start[i])
        length = self._end[i] - self._start[i]
        self._s[i] = self._start[i] + (float(rng.uniform(0, 0.8 * length)) if cfg.random_start else 0.0)
        self._steps[i] = 0
        if cfg.mu_range is not None:
            self._mu[i] = float(rng.uniform(*cfg.mu_range))
        v0 = cfg.v0_mps
        if cfg.random_start:
            road = self._pool_roads[k] if cfg.procedural else self.road
            v0 = episodes.safe_start(road, self.envelope, cfg, self._s[i] - self._start[i], self._mu[i])
        self._y[i] = (cfg.n0_m, 0.0, v0, 0.0)
        if self.render_mode is not None:
            self._trails[i] = [self._world(i)]

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        if seed is not None:
            seeds = (
                [seed + i for i in range(self.num_envs)] if isinstance(seed, int | np.integer) else list(seed)
            )
            if len(seeds) != self.num_envs or not all(
                isinstance(sd, int | np.integer) and not isinstance(sd, bool) and sd >= 0 for sd in seeds
            ):
                raise ValueError(
                    f"DescentVectorEnv.reset: seed must be an int >= 0 or {self.num_envs} of them (one per "
                    f"rider), got {seed!r}"
                )
            self._rngs = [gym.utils.seeding.np_random(sd)[0] for sd in seeds]
        for i in range(self.num_envs):
            self._reset_one(i)
        self._done[:] = False
        return self._obs(), self._info(None, None)

    def step(self, actions):
        a = np.asarray(actions, dtype=float)
        if a.shape != (self.num_envs, 2):
            raise ValueError(
                f"DescentVectorEnv.step: actions must have shape ({self.num_envs}, 2), a row (a_x, a_y) per "
                f"rider, got {a.shape}"
            )
        bad = ~np.isfinite(a).all(axis=1) & ~self._done
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(f"DescentVectorEnv.step: rider {i}'s action must be finite, got {a[i].tolist()}")
        a = np.where(self._done[:, None], 0.0, a)
        live = ~self._done
        for i in np.flatnonzero(self._done):  # NEXT_STEP autoreset: these only reset now
            self._reset_one(i)
        out = self._advance(a)
        self._y = np.where(live[:, None], out["y"], self._y)
        self._s = np.where(live, out["s"], self._s)
        self._steps += live
        terminated = live & (out["crashed"] | out["stalled"] | out["finished"])
        truncated = live & ~terminated & (self._steps >= self._max_steps)
        reward = np.where(live, out["reward"], 0.0)
        done = terminated | truncated
        info = self._info(out, live)
        obs = self._obs()
        if self.render_mode is not None:
            for i in np.flatnonzero(live):
                self._trails[i].append(self._world(i))
        if self.autoreset_mode == gym.vector.AutoresetMode.SAME_STEP and done.any():
            # the episode's last observation and info under "final_obs" / "final_info" (with
            # their "_" masks, as gymnasium's sync vector env), the next episode's first in obs
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = obs[i].copy()
            last = {k: info[k].copy() for k in INFO_KEYS}
            for i in np.flatnonzero(done):
                self._reset_one(i)
            obs = self._obs()
            info = self._info(out, live & ~done)  # the reset riders' info is their new episode's first
            info["final_obs"] = final_obs
            info["_final_obs"] = done.copy()
            info["final_info"] = {**last, **{f"_{k}": done.copy() for k in last}}
            info["_final_info"] = done.copy()
            done[:] = False
        self._done = done
        return obs, reward, terminated, truncated, info

    # ------------------------------------------------------------------ rendering
    def _rider_road(self, i: int) -> Road:
        return self._pool_roads[self._road_of[i]] if self.config.procedural else self.road

    def _world(self, i: int) -> np.ndarray:
        """Rider i's plan position on its own road."""
        road = self._rider_road(i)
        return road.world(road.s_m[0] + self._s[i] - self._start[i], self._y[i, 0])[:2]

    def render(self) -> tuple[np.ndarray, ...] | None:
        """``rgb_array``: each rider's (H, W, 3) uint8 plan view (see the class docstring)."""
        if self.render_mode is None:
            return None
        from descent_env.env.render import EnvView

        frames = []
        for i in range(self.num_envs):
            k = int(self._road_of[i])
            if k not in self._views:
                self._views[k] = EnvView(self._rider_road(i))
            trail = np.array(self._trails[i]) if self._trails[i] else self._world(i)[None, :]
            frames.append(self._views[k].draw(trail, float(self._y[i, 2]), float(self._y[i, 3])))
        return tuple(frames)

    def close(self, **kwargs: Any) -> None:
        for view in self._views.values():
            view.close()
        self._views = {}
        self.single.close()
        super().close(**kwargs)

    def __getstate__(self) -> dict:
        """Pickled and deep-copied without the figures (rebuilt at the next render)."""
        return {**self.__dict__, "_views": {}}

    def _info(self, out: dict[str, np.ndarray] | None, live: np.ndarray | None) -> dict[str, np.ndarray]:
        """The riders' infos by the scalar env's keys (arrays), each with its ``_key`` mask
        (all True: every rider reports every key, as in gymnasium's sync vector env)."""
        r = self.config.rider
        riders = {"mu": self._mu, "mass_kg": r.mass_kg, "cda_m2": r.cda_m2, "max_power_w": r.max_power_w}
        info = info_arrays(self._s, self._y, out, riders, live)
        return {**info, **{f"_{k}": np.ones(self.num_envs, dtype=bool) for k in info}}

    def _advance(self, actions: np.ndarray) -> dict[str, np.ndarray]:
        """One step of every rider (the core's ``advance``), each to its own finish line; the
        residual env's actions on top of the line controller's."""
        if self._plan is not None:
            actions = _with_base(actions, self.road.s_m, self._plan, self._s, self._y, self.config)
        return advance(self.road, self.envelope, self.config, self._s, self._y, actions, self._mu, self._end,
                       self._potential)  # fmt: skip

    def _obs(self) -> np.ndarray:
        mu = self._mu if self.config.mu_range is not None else None
        pool = (self._start, self._end) if self.config.procedural else (None, None)
        return observe(self.road, self.envelope, self.config, self.single.preview, self._s, self._y, mu,
                       self._rngs, *pool, map_road=self.map_road, extra=self._extra)  # fmt: skip
