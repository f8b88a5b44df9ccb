"""Model-predictive control on the minimum-time OCP: from the measured state, the OCP over
a horizon ahead (one parametric NLP, :func:`ocp.min_time.parametric_nlp`, built once per
rider model), the start of its plan applied with the replay's light feedback, re-solved
every few steps from the previous plan shifted (IPOPT warm-started with its multipliers).

The horizon's end is bounded by the map's quasi-steady speed along its minimum-curvature
line there (as the line planner's profile, for the model's μ and with the MPC's margins),
so that a plan does not run into a bend beyond the horizon faster than it can brake for it
(an approximation: that speed is the quasi-steady one along that line). A solve that
fails, or (with ``realtime``) takes longer than the ride until the next re-plan (late: in a
rider's real time its plan would not be there yet), is not used: the previous plan goes on, shifted,
over the first half of its horizon; beyond, the centerline law takes over
(:class:`~descent_env.controllers.heuristic.CenterlineController`: back to the centerline,
braking to a cautious curvature speed) until a solve succeeds again. All are counted.

The model is the MPC's own: the env's nominal rider (``env.config.rider``) on the env's
map (``env.map_road``), or, ``adaptive``, the nominal rider with μ estimated from
observation entries 3-6 (the envelope's reach about its interior point, braking,
accelerating, left, right, in g: what every controller and agent gets from the env), as
the μ whose envelope under the rider's loads has that reach (:func:`estimate_mu`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from descent_env.controllers.heuristic import CenterlineController
from descent_env.env import (
    LINE_INSET_M,
    DescentEnv,
    line_plan,
    require_scaled_actions,
    road_line,
    scaled_action,
)
from descent_env.envelope.query import Envelope
from descent_env.errors import check_number
from descent_env.physics.loads import Loads
from descent_env.physics.params import GRAVITY_MPS2
from descent_env.planning.qss import qss_profile
from descent_env.planning.tracking import tracking_accel
from descent_env.solvers import solve
from ocp.min_time import (
    A_SCALE,
    CHI_MAX_RAD,
    MAX_TURN_PER_STEP_RAD,
    ROAD_PARAMETERS,
    V_SCALE,
    initial_guess,
    parametric_nlp,
)

#: How far into its horizon an old plan is ridden when new ones fail: its end (free, with
#: no terminal state but the speed bound) is no guide.
TRUSTED_SHARE = 0.5
MU_STEP = 0.01  # the adaptive model's μ is rounded to this (one NLP built per value)
_clock = time.perf_counter  # a solve's wall time (tests replace it)


@dataclass(frozen=True)
class MpcOptions:
    """Options of :class:`MpcController`.

    ``horizon_m`` ahead, on nodes ``spacing_m`` apart; a new plan every ``replan_every``
    env steps; the plan keeps ``gg_margin_mps2`` inside the envelope and
    ``lateral_margin_m`` inside the edges (both on top of the env's own), leaving its
    feedback room; IPOPT stops at ``tol`` or ``max_iter``. ``realtime``: a solve slower
    than the ride time until the next re-plan is late and its plan is not used (False:
    every plan is used, whatever its wall time; the counts still say how many were late).
    ``adaptive``: μ estimated from the observation (module docstring); ``model_mu``: plan
    with the nominal rider at this μ instead (e.g. a robustness study's planning μ)."""

    horizon_m: float = 150.0
    spacing_m: float = 2.0
    replan_every: int = 2
    gg_margin_mps2: float = 0.1
    lateral_margin_m: float = 0.1
    tol: float = 1e-3
    max_iter: int = 60
    realtime: bool = False
    adaptive: bool = False
    model_mu: float | None = None  # the μ planned with (None: the env's nominal rider's)

    def __post_init__(self) -> None:
        check_number("MpcOptions.horizon_m", self.horizon_m, 10.0, 5000.0)
        check_number("MpcOptions.spacing_m", self.spacing_m, 0.25, 10.0)
        if not self.horizon_m >= 4 * self.spacing_m:
            raise ValueError(
                f"MpcOptions.horizon_m: must be at least 4 x spacing_m = {4 * self.spacing_m:g} m, "
                f"got {self.horizon_m!r}"
            )
        for name in ("replan_every", "max_iter"):
            check_number(f"MpcOptions.{name}", getattr(self, name), 1, 10_000, integer=True)
        check_number("MpcOptions.gg_margin_mps2", self.gg_margin_mps2, 0.0, 10.0)
        check_number("MpcOptions.lateral_margin_m", self.lateral_margin_m, 0.0, 10.0)
        check_number("MpcOptions.tol", self.tol, 0.0, 1.0, low_open=True)
        check_number("MpcOptions.model_mu", self.model_mu, 0.05, 2.0, optional=True)
        for name in ("realtime", "adaptive"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"MpcOptions.{name}: must be True or False, got {getattr(self, name)!r}")

    @property
    def nodes(self) -> int:
        return int(round(self.horizon_m / self.spacing_m)) + 1


#: IPOPT from the previous plan: start at its primal-dual point with a small barrier.
WARM_IPOPT = {
    "warm_start_init_point": "yes",
    "warm_start_bound_push": 1e-6,
    "warm_start_slack_bound_push": 1e-6,
    "warm_start_mult_bound_push": 1e-6,
    "mu_strategy": "monotone",
    "mu_init": 1e-5,
    "acceptable_tol": 1e-3,
    "acceptable_iter": 3,
}


def estimate_mu(envelope: Envelope, loads: Loads, reach_g: np.ndarray, margin_mps2: float = 0.0) -> float:
    """The μ (within the envelope table's range) whose envelope, under ``loads`` and with
    the env's g-g margin, reaches as far left and right about its interior point as
    ``reach_g`` says (observation entries 3-6, in g; the lateral two are used): the lateral
    reach is the friction's (no power limit acts sideways), so it fixes μ; by bisection
    on its mean."""
    target = 0.5 * (float(reach_g[2]) + float(reach_g[3])) * GRAVITY_MPS2
    lo, hi = float(envelope.mu_grid[0]), float(envelope.mu_grid[-1])

    def reach(mu: float) -> float:
        return float(np.mean(envelope.radius(np.array([0.0, np.pi]), loads, margin_mps2, mu)))

    if not np.isfinite(target) or target <= reach(lo):
        return lo
    if target >= reach(hi):
        return hi
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if reach(mid) < target else (lo, mid)
    return 0.5 * (lo + hi)


class MpcController:
    """The MPC (module docstring) as a controller of ``env``: ``controller(obs) -> action``,
    ``reset()`` after each ``env.reset``; :meth:`stats` gives the solves' wall times and
    counts of the last episode."""

    def __init__(self, env: DescentEnv, options: MpcOptions = MpcOptions()) -> None:
        require_scaled_actions(env.config, "MPC")
        self.env, self.options = env, options
        cfg = env.config
        self._margin = cfg.gg_margin_mps2 + options.gg_margin_mps2
        self._inset = cfg.lateral_margin_m + options.lateral_margin_m
        env.base_envelope.check_margin(self._margin, "MPC")
        if options.model_mu is not None:
            lo, hi = (float(m) for m in env.base_envelope.mu_grid[[0, -1]])
            if not lo <= options.model_mu <= hi:
                raise ValueError(f"MpcOptions.model_mu: must lie in the g-g table's μ range "
                                 f"[{lo:g}, {hi:g}], got {options.model_mu!r}")  # fmt: skip
            env.base_envelope.with_rider(replace(cfg.rider, mu=options.model_mu)).check_margin(
                self._margin, "MPC"
            )
        self._nlps: dict[float, object] = {}
        self._road = None
        self._fallback = CenterlineController(env)  # the safe law where no plan is left
        self.reset()

    # ------------------------------------------------------------------ episode
    def reset(self) -> None:
        """A new episode: the map's terminal speeds (once per map), no plan, counts zeroed."""
        env = self.env
        if env.map_road is not self._road:
            self._road, self._terminals = env.map_road, {}
            turn = float(np.abs(env.map_road.omega_z).max()) * self.options.spacing_m
            if turn > MAX_TURN_PER_STEP_RAD:
                raise ValueError(
                    f"MpcOptions.spacing_m: {self.options.spacing_m:g} m steps over {env.map_road.name}'s "
                    f"tightest bend (radius {self.options.spacing_m / turn:.1f} m; at most "
                    f"{MAX_TURN_PER_STEP_RAD * self.options.spacing_m / turn:.2f} m: 30° of it a step)"
                )
        opts = self.options
        self._mu = None if opts.adaptive else float(opts.model_mu or self.env.config.rider.mu)
        self._plan = None  # (s grid, columns (nodes, 5), x, lam_x, lam_g)
        self._steps = 0
        self.solve_ms: list[float] = []
        self.ride_ms: list[float] = []
        self.late = self.failed = self.fallback_steps = 0
        self._fallback.reset()

    def _terminal_speed(self) -> np.ndarray:
        """The map's quasi-steady speeds along its minimum-curvature line for the model's μ
        (the horizon's end bound), once per map and μ."""
        if self._mu not in self._terminals:
            road = self._road
            envelope = self.env.base_envelope.with_rider(replace(self.env.config.rider, mu=self._mu))
            line = road_line(road, LINE_INSET_M + self._inset)
            self._terminals[self._mu] = qss_profile(road, envelope, n_m=line, margin_mps2=self._margin).v_mps
        return self._terminals[self._mu]

    def stats(self) -> dict[str, float | int]:
        """The last episode's solves: wall time (median, p95, max, ms), the real-time
        factor at p95 (ride time between re-plans per solve time, its 5th percentile),
        late and failed solves, steps ridden on the fallback law."""
        ms = np.asarray(self.solve_ms) if self.solve_ms else np.zeros(1)
        factor = np.asarray(self.ride_ms) / np.maximum(ms, 1e-9) if self.solve_ms else np.zeros(1)
        return {
            "solves": len(self.solve_ms),
            "solve_ms_median": float(np.median(ms)),
            "solve_ms_p95": float(np.percentile(ms, 95)),
            "solve_ms_max": float(ms.max()),
            "realtime_factor_p95": float(np.percentile(factor, 5)),
            "late_solves": self.late,
            "failed_solves": self.failed,
            "fallback_steps": self.fallback_steps,
        }

    # ------------------------------------------------------------------ control
    def __call__(self, obs: np.ndarray | None = None) -> np.ndarray:
        env, opts = self.env, self.options
        cfg = env.config
        if self._mu is None:  # adaptive: μ from the first observation (nominal without one)
            self._adapt(obs)
        if self._steps % opts.replan_every == 0 and env.road.length_m - env.s_m > 2 * opts.spacing_m:
            self._replan()
        self._steps += 1
        at = np.array([env.s_m + 0.5 * cfg.ds_m])
        if self._plan is None or (at[0] > self._trusted_to and not self._to_finish):
            self.fallback_steps += 1
            return self._fallback(obs)
        s_grid, columns = self._plan[:2]
        here = np.array([env.s_m])
        ax, ay = tracking_accel(s_grid, columns, at, env.state[None, :], states_at_m=here)[0]
        return scaled_action(cfg, ax, ay).astype(np.float32)

    def _adapt(self, obs: np.ndarray | None) -> None:
        """μ from the observed reach (once, at the episode's first observation: the reach
        is exact, so later readings would give the same μ); the nominal one without it."""
        env = self.env
        if obs is None:
            self._mu = float(self.options.model_mu or env.config.rider.mu)
            return
        n, chi, v, _ = env.state
        loads = Loads.at(env.map_road, env.s_m, n, chi, v)
        mu = estimate_mu(
            env.base_envelope, loads, np.asarray(obs, dtype=float)[3:7], env.config.gg_margin_mps2
        )
        self._mu = round(round(mu / MU_STEP) * MU_STEP, 6)

    def _nlp(self):
        """The NLP for the model's μ (IPOPT with the warm-start settings: at the first solve
        of an episode too, from the line plan; the cold defaults failed more there)."""
        key = self._mu
        if key not in self._nlps:
            rider = replace(self.env.config.rider, mu=self._mu)
            envelope = self.env.base_envelope.with_rider(rider).rounded(2.0)
            opts = self.options
            self._nlps[key] = parametric_nlp(envelope, opts.nodes, self._margin, opts.max_iter, opts.tol,
                                             WARM_IPOPT)  # fmt: skip
        return self._nlps[key]

    def _replan(self) -> None:
        env, opts = self.env, self.options
        road = env.map_road
        nodes = opts.nodes
        n0, chi0, v0, _ = (float(x) for x in env.state)
        s0 = float(env.s_m)
        end = min(s0 + opts.horizon_m, road.length_m)
        s = np.linspace(s0, end, nodes)
        # built once per model and map, not part of a solve's time: the NLP, the terminal
        # speeds, the first guess
        solver = self._nlp()
        terminal = self._terminal_speed()
        if self._plan is None:
            line_plan(self.env.map_road, self.env.base_envelope, self.env.config)
        t0 = _clock()
        p = np.concatenate([*(road.interp(s, k) for k in ROAD_PARAMETERS), np.diff(s)])
        wl = road.interp(s, "width_left_m") - self._inset
        wr = road.interp(s, "width_right_m") - self._inset
        wl[:2] += self._inset  # the start lies where the rider is, maybe inside the margin
        wr[:2] += self._inset
        v_hi = np.full(nodes, 40.0 / V_SCALE)
        if end < road.length_m - 1e-9:  # never into a bend beyond the horizon it cannot brake for
            v_hi[-1] = max(float(np.interp(end, road.s_m, terminal)), 1.0) / V_SCALE
        inf = np.full(nodes, np.inf)
        lbx = np.concatenate([-wr, np.full(nodes, -CHI_MAX_RAD), np.full(nodes, 1.0 / V_SCALE), -inf, -inf])
        ubx = np.concatenate([wl, np.full(nodes, CHI_MAX_RAD), v_hi, inf, inf])
        v0c = min(max(v0, 1.0), 40.0)
        for k, value in ((0, n0), (nodes, chi0), (2 * nodes, v0c / V_SCALE)):
            lbx[k] = ubx[k] = value
        x0, lam_x, lam_g = self._guess(s)
        x0 = np.clip(x0, lbx, ubx)
        n_def = 3 * (nodes - 1)
        args = dict(x0=x0, p=p, lbx=lbx, ubx=ubx,
                    lbg=np.concatenate([np.zeros(n_def), np.full(2 * nodes, -np.inf)]),
                    ubg=np.zeros(n_def + 2 * nodes))  # fmt: skip
        if lam_x is not None:
            args.update(lam_x0=lam_x, lam_g0=lam_g)
        out = self._solved(solver, args)
        wall = _clock() - t0
        ride = opts.replan_every * env.config.ds_m / max(v0, 1e-3)
        self.solve_ms.append(1e3 * wall)
        self.ride_ms.append(1e3 * ride)
        if out is None:
            self.failed += 1
            return
        if wall > ride:
            self.late += 1
            if opts.realtime:
                return
        x = np.asarray(out["x"]).ravel()
        xs = x.reshape(5, nodes)
        columns = np.column_stack([xs[0], xs[1], xs[2] * V_SCALE, xs[3] * A_SCALE, xs[4] * A_SCALE])
        self._plan = (s, columns, x, np.asarray(out["lam_x"]).ravel(), np.asarray(out["lam_g"]).ravel())
        # ridden to its end if that is the finish, else over its first part (TRUSTED_SHARE)
        self._to_finish = end >= road.length_m - 1e-9
        self._trusted_to = end if self._to_finish else s0 + TRUSTED_SHARE * (end - s0)

    @staticmethod
    def _solved(solver, args: dict) -> dict | None:
        """IPOPT's result, None when it did not converge (KeyboardInterrupt on Ctrl-C)."""
        out = solve(solver, **args)
        return out if solver.stats()["success"] else None

    @property
    def model_mu(self) -> float | None:
        """The μ the MPC plans with (None before an adaptive MPC's first observation)."""
        return self._mu

    @property
    def plan_end_m(self) -> float | None:
        """Where the plan in use ends (None: no plan yet)."""
        return None if self._plan is None else float(self._plan[0][-1])

    def _guess(self, s: np.ndarray):
        """x0 (and the multipliers) on grid ``s``: the previous plan shifted (held beyond
        its end), else the line plan's quasi-steady profile."""
        nodes = len(s)
        if self._plan is None:
            profile = line_plan(self.env.map_road, self.env.base_envelope, self.env.config)[0]
            return initial_guess(s, None, profile), None, None
        s_old, _, x, lam_x, lam_g = self._plan
        mid_old, mid = 0.5 * (s_old[1:] + s_old[:-1]), 0.5 * (s[1:] + s[:-1])

        def shift(values: np.ndarray, blocks: int, grid_old, grid) -> np.ndarray:
            rows = values.reshape(blocks, len(grid_old))
            return np.concatenate([np.interp(grid, grid_old, row) for row in rows])

        n_def = 3 * (nodes - 1)
        return (
            shift(x, 5, s_old, s),
            shift(lam_x, 5, s_old, s),
            np.concatenate([shift(lam_g[:n_def], 3, mid_old, mid), shift(lam_g[n_def:], 2, s_old, s)]),
        )


def options_from_spec(arg: str, adaptive: bool = False) -> MpcOptions:
    """The options of an ``mpc`` spec's argument: empty (the defaults), a horizon in m
    (``mpc:200``) or ``FIELD=VALUE`` pairs of :class:`MpcOptions` joined by commas
    (``mpc:horizon_m=200,replan_every=2,gg_margin_mps2=0.2``); checked, with clear errors."""
    if not arg:
        return MpcOptions(adaptive=adaptive)
    if "=" not in arg:
        try:
            horizon = float(arg)
        except ValueError:
            raise ValueError(f"mpc: {arg!r} is neither a horizon in m nor FIELD=VALUE pairs") from None
        return MpcOptions(horizon_m=horizon, adaptive=adaptive)
    names = {f for f in MpcOptions.__dataclass_fields__ if f != "adaptive"}
    values: dict[str, object] = {}
    for pair in arg.split(","):
        name, _, text = pair.partition("=")
        if name not in names:
            raise ValueError(f"mpc: unknown option {name!r} (one of {', '.join(sorted(names))})")
        kind = float if name == "model_mu" else type(getattr(MpcOptions, name))
        try:
            values[name] = {"True": True, "False": False}[text] if kind is bool else kind(text)
        except (KeyError, ValueError):
            what = {bool: "True or False", int: "an integer", float: "a number"}[kind]
            raise ValueError(f"mpc: {name} must be {what}, got {text!r}") from None
    return MpcOptions(**values, adaptive=adaptive)
