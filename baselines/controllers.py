"""Controllers with one interface: ``controller(obs) -> action`` for the env they were made
for, and ``reset()`` after each ``env.reset`` (the rider may have been drawn anew).

Specs for :func:`make_controller` (and the CLI's ``--controller``):

- ``heuristic``: follow the centerline at a cautious curvature speed
  (:class:`~descent_env.controllers.heuristic.CenterlineController`);
- ``line`` / ``line:DELTA``: the map's minimum-curvature line at its quasi-steady speed,
  with a g-g margin of DELTA m/s² (default 0.3), replayed with feedback
  (:class:`~descent_env.controllers.heuristic.LineController`): a planner without optimal control;
- ``ocp``: the OCP solved for the env's nominal rider and start, replayed with light
  feedback on n and v (:class:`~descent_env.controllers.replay.ReplayController`). The bare optimum
  rides on the road's and the envelope's edges, leaving the feedback no room, so this
  plan keeps :data:`REPLAY_MARGINS` (0.2 m, 0.2 m/s²; +0.2 % of time on l218-like);
  ``ocp:SOL.npz`` replays a saved Solution instead;
- ``ocp-open`` / ``ocp-open:SOL.npz``: the bare optimum (or a saved one), open loop;
- ``ocp-resolve``: the OCP re-solved for the rider of each episode (its true μ, mass, ...)
  with the replay margins, replayed with feedback: a planner that knew the conditions;
- ``mpc`` / ``mpc:HORIZON_M`` / ``mpc:FIELD=VALUE,...``: model-predictive control, the OCP
  re-solved over a horizon ahead (default 150 m) from the measured state, for the env's
  nominal rider (:class:`ocp.mpc.MpcController`; fields of :class:`ocp.mpc.MpcOptions`);
  ``mpc-adaptive[:...]``: the same with μ estimated from the observed envelope reach;
- ``sb3:MODEL`` (a run folder or its ``.zip``): a trained policy, deterministic.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from descent_env.controllers.heuristic import CenterlineController, LineController
from descent_env.controllers.replay import ReplayController
from descent_env.env import LINE_MARGIN_MPS2, DescentEnv
from descent_env.physics.params import RiderBike

REPLAY_MARGINS = (0.2, 0.2)  # (lateral m, g-g m/s²) added to the env's for a closed-loop replay


def solve_for_env(env: DescentEnv, rider: RiderBike | None = None, margins: tuple[float, float] = (0.0, 0.0)):
    """The OCP of the env's task: its road (as its map has it: ``env.map_road``, the road
    itself unless the env has survey noise), start state, margins (plus ``margins``:
    lateral m, g-g m/s²) and grid (Δs), for ``rider`` (default the env's nominal rider).
    Raises when IPOPT does not converge."""
    from ocp.min_time import OcpOptions, solve_min_time

    cfg = env.config
    rider = rider or cfg.rider
    options = OcpOptions(
        spacing_m=min(cfg.ds_m, 2.0),
        v0_mps=cfg.v0_mps,
        n0_m=cfg.n0_m,
        chi0_rad=0.0,
        gg_margin_mps2=cfg.gg_margin_mps2 + margins[1],
        lateral_margin_m=cfg.lateral_margin_m + margins[0],
    )
    sol = solve_min_time(env.map_road, rider, options, envelope=env.base_envelope.with_rider(rider))
    if not sol.converged:
        raise RuntimeError(
            f"OCP on {env.map_road.name} did not converge ({sol.status}); no optimum to replay"
        )
    return sol


class Replay:
    """A Solution's controls replayed (with feedback unless ``open_loop``)."""

    def __init__(self, env: DescentEnv, solution, open_loop: bool = False) -> None:
        self.env, self.solution, self.open_loop = env, solution, open_loop
        self._inner = ReplayController(env, solution, feedback=not open_loop, inset_m=0.0)

    def reset(self) -> None:
        pass

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self._inner(obs)


class Resolve(Replay):
    """The OCP re-solved for each episode's rider (cached by its parameters)."""

    def __init__(self, env: DescentEnv) -> None:
        self.env, self._cache = env, {}
        super().__init__(env, self._solution())

    def _solution(self):
        rider = self.env.envelope.rider
        key = tuple(sorted(rider.as_dict().items()))
        if key not in self._cache:
            self._cache[key] = solve_for_env(self.env, rider, REPLAY_MARGINS)
        return self._cache[key]

    def reset(self) -> None:
        self.solution = self._solution()
        self._inner = ReplayController(self.env, self.solution, feedback=True, inset_m=0.0)


class Policy:
    """A trained SB3 policy (see :func:`baselines.train.load_agent`)."""

    def __init__(self, env: DescentEnv, path: str | Path) -> None:
        from baselines.train import load_agent

        self.agent = load_agent(path)
        self.agent.check_env(env)

    def reset(self) -> None:
        pass

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.agent.act(obs)


def env_for(spec: str, **env_kwargs: Any) -> DescentEnv:
    """The env of a task (``env_kwargs``) as ``spec`` observes it and acts in it: an
    agent's own preview and action scales (:func:`baselines.train.observation_kwargs`)
    unless the task sets them."""
    kind, _, arg = spec.partition(":")
    if kind == "sb3" and arg:
        from baselines.train import observation_kwargs

        env_kwargs = {**observation_kwargs(arg), **env_kwargs}
    return DescentEnv(**env_kwargs)


SPEC_HELP = ("heuristic | line[:DELTA] | ocp[:SOL.npz] | ocp-open[:SOL.npz] | ocp-resolve | "
             "mpc[:HORIZON_M] | mpc-adaptive[:HORIZON_M] | sb3:RUN")  # fmt: skip
KINDS = ("heuristic", "line", "ocp", "ocp-open", "ocp-resolve", "mpc", "mpc-adaptive", "sb3")


def check_spec(spec: str) -> None:
    """A clear error now, before any work, when ``spec`` names no controller: an unknown
    kind, a margin that is not a finite number >= 0, a solution or run that is not there."""
    kind, _, arg = spec.partition(":")
    if kind == "line" and arg:
        try:
            delta = float(arg)
        except ValueError:
            delta = float("nan")
        if not (np.isfinite(delta) and 0 <= delta <= 10):
            raise ValueError(f"controller {spec!r}: the line's g-g margin must be a number in [0, 10] m/s²")
    elif kind in ("ocp", "ocp-open") and arg:
        if not Path(arg).is_file():
            raise FileNotFoundError(f"{arg}: no such solution file (controller {spec!r})")
    elif kind == "sb3" and arg:
        from baselines.train import run_meta

        run_meta(arg)  # the run folder or model and its meta.json, or a clear error
    elif kind in ("mpc", "mpc-adaptive"):
        from ocp.mpc import options_from_spec

        try:
            options_from_spec(arg)
        except ValueError as e:
            raise ValueError(f"controller {spec!r}: {e}") from None
    elif not ((kind in ("heuristic", "ocp-resolve", "line", "ocp", "ocp-open")) and not arg):
        raise ValueError(f"unknown controller {spec!r}; use {SPEC_HELP}")


def make_controller(spec: str, env: DescentEnv):
    """A controller from its spec (see the module docstring)."""
    kind, _, arg = spec.partition(":")
    if kind == "heuristic" and not arg:
        return CenterlineController(env)
    if kind == "line":
        check_spec(spec)
        return LineController(env, float(arg) if arg else LINE_MARGIN_MPS2)
    if kind in ("ocp", "ocp-open"):
        from ocp.solution import Solution

        if arg and not Path(arg).is_file():
            raise FileNotFoundError(f"{arg}: no such solution file (controller {spec!r})")
        closed = kind == "ocp"
        if arg:
            sol = Solution.load(arg)
            # a plan of the road, or of the map the env shows (a GPS survey of it)
            if (
                sol.road_name not in (env.road.name, env.map_road.name)
                or sol.s_m[-1] > env.road.length_m + 1e-6
            ):
                raise ValueError(
                    f"{arg}: a solution for road {sol.road_name!r} ({sol.s_m[-1]:.0f} m), not for "
                    f"{env.road.name!r} ({env.road.length_m:.0f} m) (controller {spec!r})"
                )
            if not sol.converged:
                raise ValueError(f"{arg}: not an optimum ({sol.status}); replay only a converged solution")
        else:
            sol = solve_for_env(env, margins=REPLAY_MARGINS if closed else (0.0, 0.0))
        return Replay(env, sol, open_loop=not closed)
    if kind == "ocp-resolve" and not arg:
        return Resolve(env)
    if kind in ("mpc", "mpc-adaptive"):
        from ocp.mpc import MpcController, options_from_spec

        check_spec(spec)
        return MpcController(env, options_from_spec(arg, adaptive=kind == "mpc-adaptive"))
    if kind == "sb3" and arg:
        return Policy(env, arg)
    raise ValueError(f"unknown controller {spec!r}; use {SPEC_HELP}")


def policy_source(spec: str):
    """The benchmark's resolver (entry point ``descent.policies``): a controller spec, or
    an SB3 run folder or ``.zip`` given bare, as a :class:`descent_env.bench.PolicySource`;
    None for a string that is neither (e.g. ``module:function``)."""
    from descent_env.bench.evaluate import PolicySource

    kind, _, arg = spec.partition(":")
    if kind not in KINDS:
        path = Path(spec)
        if not (path.is_dir() or path.suffix == ".zip"):
            return None
        spec, kind, arg = f"sb3:{spec}", "sb3", spec
    check_spec(spec)
    env_kwargs = {}
    if kind == "sb3":
        from baselines.train import observation_kwargs

        env_kwargs = observation_kwargs(arg)
    return PolicySource(lambda env: make_controller(spec, env), env_kwargs)
