"""The minimum-time OCP in the spatial domain (DESIGN §5): declare → transcribe → solve →
sample.

States (n, χ, v), controls (a_x, a_y), cost t = ∫ ds / ṡ. Direct collocation with the
trapezoidal rule on a uniform grid in s; controls linear between nodes; the state
equations from :mod:`descent_env.physics.dynamics` (xp = casadi) and, at every node, the g-g
envelope's smooth constraint (:meth:`Envelope.casadi_function`) under the node's loads:
gravity rotated into the driving frame and the normal acceleration of the 3D road.
Exact derivatives through CasADi; IPOPT. Variables are scaled (v by 10 m/s, a by g).
The initial guess is the quasi-steady forward-backward profile on the centerline (or a
previous Solution: warm start). When IPOPT does not converge the Solution says so and
carries the solver's status; it is never presented as optimal.
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from types import SimpleNamespace

import casadi as ca
import numpy as np

from descent_env.envelope.query import Envelope
from descent_env.errors import check_number
from descent_env.physics import dynamics as dyn
from descent_env.physics.params import GRAVITY_MPS2, RiderBike
from descent_env.planning.qss import QssProfile, qss_profile
from descent_env.road.ribbon import Road
from descent_env.solvers import solve
from ocp.solution import Solution

V_SCALE = 10.0
A_SCALE = GRAVITY_MPS2
CHI_MAX_RAD = 1.2
MAX_NODES = 200_000  # about 5 GB of IPOPT's memory; arcalis at 1 m needs 18,400 nodes
MIN_SPACING_M = 0.05
MAX_TURN_PER_STEP_RAD = math.pi / 6  # the tightest bend's turn per grid step


@dataclass(frozen=True)
class OcpOptions:
    """Options of :func:`solve_min_time`. Give ``nodes`` or ``spacing_m`` (default 2 m).

    ``v0_mps`` None leaves the start speed free (rarely wanted: the optimum then starts
    as fast as the first bend allows); ``n0_m``/``chi0_rad`` None leave them free.
    ``fixed_line`` (s, n) fixes the line (e.g. a rider's, mapped onto the road): only the
    speed is optimised, χ and a_y follow from the line through the state equations.
    ``line_band`` (s, n_low, n_high) keeps the line inside a band instead (e.g. a rider's
    line within the accuracy of its GPS); the band is cut to the usable road.

    ``control_rate_weight``: the trapezoidal rule only sees the mean of neighbouring
    controls, so controls that alternate from node to node cost nothing; a small penalty
    on their change (ε Σ Δa², in seconds) removes that null space (and cuts IPOPT's
    iterations on l218-like from 152 to 39). At the default it lengthens the optimal time
    by 2 ms (0.002 %) there; the reported time is the ride's, from the states, not the
    objective.

    ``corner_rounding_deg``: the OCP uses :meth:`Envelope.rounded`, never larger than the
    exact envelope (so the exact numpy check still holds); 2° cut IPOPT's iterations from
    49 to 33 on l218-like (+0.004 % of time) and from 416 to about 230 on a hairpin
    stretch of arcalis. 0 uses the exact table.

    ``window_m``: a course longer than 4 windows is solved as a chain of windows of
    ``window_m`` + ``window_overlap_m`` (one NLP of that size, built once, the road its
    parameter), each from the state the previous one reached at its handover and from its
    overlap as the guess; a window's last ``window_overlap_m`` (where its free end lets it
    skip the braking for what lies beyond) is dropped and re-solved by the next. The
    optimum's dependence on the road ahead reaches no further than a braking distance and a
    bend's line (tens of metres; 300 m is several times that), so the chain is the
    whole-course optimum: on l218-like the two agree within 0.01 % (a test); on the 18 km
    arcalis at 2 m, 1,083.0781 s against 1,083.0777 s for one NLP of 9,212 nodes, in 24 s
    instead of 188 s (docs/OCP.md). Shorter courses are one NLP (as fast as windows up to a
    few thousand nodes).
    ``Solution.extra["window_overlap_dv_mps"]`` gives, per handover, how far the window's
    speed was from the next one's over the first half of its overlap (about 0 when the
    horizon was long enough). None: one NLP, whatever the length.
    """

    nodes: int | None = None
    spacing_m: float | None = None
    s_start_m: float | None = None
    s_end_m: float | None = None
    v0_mps: float | None = 10.0
    n0_m: float | None = 0.0
    chi0_rad: float | None = 0.0
    v_end_mps: float | None = None  # final state: free unless given
    n_end_m: float | None = None
    gg_margin_mps2: float = 0.0
    lateral_margin_m: float = 0.0
    v_min_mps: float = 1.0
    v_max_mps: float = 40.0
    max_iter: int = 1000
    tol: float = 1e-8
    verbose: bool = False
    fixed_line: tuple[np.ndarray, np.ndarray] | None = None  # (s_m, n_m): optimise speed only
    line_band: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # (s_m, n_low_m, n_high_m)
    control_rate_weight: float = 1e-4  # s per (m/s²)² of change between nodes (see docstring)
    grid_s_m: np.ndarray | None = None  # explicit node positions (e.g. a refined mesh)
    corner_rounding_deg: float = 2.0  # the envelope's corners, rounded conservatively (see docstring)
    window_m: float | None = 1000.0  # longer courses are solved in overlapping windows (see docstring)
    window_overlap_m: float = 300.0

    def __post_init__(self) -> None:
        def bad(name: str, why: str) -> ValueError:
            return ValueError(f"OcpOptions.{name}: {why}, got {getattr(self, name)!r}")

        def number(name: str, low: float, high: float, optional: bool = True, low_open: bool = False) -> None:
            check_number(
                f"OcpOptions.{name}", getattr(self, name), low, high, optional=optional, low_open=low_open
            )

        if self.nodes is not None and (isinstance(self.nodes, bool) or not isinstance(self.nodes, int)):
            raise bad("nodes", "must be an integer")
        number("nodes", 3, MAX_NODES)
        number("spacing_m", MIN_SPACING_M, 50.0)
        for name in ("s_start_m", "s_end_m", "n0_m", "n_end_m"):
            number(name, -1e7, 1e7)
        number("v_min_mps", 0.0, 10.0, optional=False, low_open=True)
        number("v_max_mps", self.v_min_mps, 100.0, optional=False, low_open=True)
        if isinstance(self.v0_mps, int | float) and self.v0_mps < self.v_min_mps:  # (NaN falls through)
            raise bad("v0_mps", f"must be at least v_min_mps = {self.v_min_mps:g} m/s: the spatial OCP "
                      "integrates dt/ds = 1/ṡ and cannot start at rest")  # fmt: skip
        number("v0_mps", self.v_min_mps, self.v_max_mps)
        number("v_end_mps", self.v_min_mps, self.v_max_mps)
        number("chi0_rad", -CHI_MAX_RAD, CHI_MAX_RAD)
        number("gg_margin_mps2", 0.0, 10.0, optional=False)
        number("lateral_margin_m", 0.0, 10.0, optional=False)
        number("max_iter", 1, 100_000, optional=False)
        number("tol", 0.0, 1.0, optional=False, low_open=True)
        number("control_rate_weight", 0.0, 1.0, optional=False)
        number("corner_rounding_deg", 0.0, 10.0, optional=False)
        number("window_m", 0.0, 1e6, low_open=True)
        number("window_overlap_m", 0.0, 1e6, optional=False, low_open=True)


def node_grid(road: Road, options: OcpOptions) -> np.ndarray:
    """The OCP's nodes: ``grid_s_m`` as given, else uniform by ``nodes`` or ``spacing_m``."""
    if options.grid_s_m is not None:
        s = np.asarray(options.grid_s_m, dtype=float)
        if s.ndim != 1 or len(s) < 3 or not np.isfinite(s).all() or (np.diff(s) <= 0).any():
            raise ValueError("OCP: grid_s_m must be >= 3 finite, increasing positions")
        if s[0] < road.s_m[0] - 1e-9 or s[-1] > road.s_m[-1] + 1e-9:
            raise ValueError(f"OCP: grid_s_m spans {s[0]:.1f}..{s[-1]:.1f} m, beyond the road")
        return s
    a = road.s_m[0] if options.s_start_m is None else float(options.s_start_m)
    b = road.s_m[-1] if options.s_end_m is None else float(options.s_end_m)
    if not a < b:
        raise ValueError(f"OCP: s_start_m ({a:g} m) must be below s_end_m ({b:g} m)")
    if not (road.s_m[0] <= a and b <= road.s_m[-1] + 1e-9):
        raise ValueError(
            f"OCP: the segment [{a:g}, {b:g}] m leaves the road, which spans "
            f"[{road.s_m[0]:g}, {road.s_m[-1]:.1f}] m"
        )
    if options.nodes is not None and options.spacing_m is not None:
        raise ValueError("OCP: give nodes or spacing_m, not both")
    if options.nodes is not None:
        if options.nodes < 3:
            raise ValueError(f"OCP: nodes must be >= 3, got {options.nodes}")
        n = int(options.nodes)
    else:
        spacing = 2.0 if options.spacing_m is None else float(options.spacing_m)
        if not spacing > 0:
            raise ValueError(f"OCP: spacing_m must be > 0, got {spacing}")
        n = max(int(round((b - a) / spacing)) + 1, 3)
    return np.linspace(a, b, n)


def check_problem(road: Road, s: np.ndarray, options: OcpOptions, envelope: Envelope | None = None) -> None:
    """Clear errors before IPOPT starts: margins, start state, grid against curvature."""
    wl = road.interp(s, "width_left_m") - options.lateral_margin_m
    wr = road.interp(s, "width_right_m") - options.lateral_margin_m
    if (wl + wr <= 0).any():
        i = int(np.argmax(wl + wr <= 0))
        width = road.interp(s[i], "width_left_m") + road.interp(s[i], "width_right_m")
        raise ValueError(
            f"OCP: the road ({width:.2f} m wide at s = {s[i]:.1f} m) is narrower than the "
            f"lateral margins (2 x {options.lateral_margin_m} m)"
        )
    if options.n0_m is not None and not (-wr[0] - 1e-6 <= options.n0_m <= wl[0] + 1e-6):
        raise ValueError(f"OCP: n0_m = {options.n0_m} lies off the usable road [{-wr[0]:.2f}, {wl[0]:.2f}] m")
    if options.n_end_m is not None and not (-wr[-1] - 1e-6 <= options.n_end_m <= wl[-1] + 1e-6):
        raise ValueError(
            f"OCP: n_end_m = {options.n_end_m} lies off the usable road [{-wr[-1]:.2f}, {wl[-1]:.2f}] m"
        )
    if envelope is not None:
        envelope.check_margin(options.gg_margin_mps2, "OCP")
    # a grid step must resolve the tightest bend: at most 30° of it (h κ ≤ π/6), the bends
    # found on the road's own grid (a coarse OCP grid could step over them)
    inside = road.s_m[(road.s_m >= s[0]) & (road.s_m <= s[-1])]
    k = np.abs(road.interp(np.concatenate([inside, 0.5 * (s[1:] + s[:-1])]), "omega_z")).max()
    h = float(np.diff(s).max())
    if k > 0 and h * k > MAX_TURN_PER_STEP_RAD:
        raise ValueError(
            f"OCP: grid spacing {h:.2f} m is too coarse for the smallest radius {1 / k:.1f} m "
            f"(at most {MAX_TURN_PER_STEP_RAD / k:.2f} m: 30° of it a step)"
        )


def solve_min_time(
    road: Road,
    rider: RiderBike,
    options: OcpOptions = OcpOptions(),
    envelope: Envelope | None = None,
    warm_start: Solution | QssProfile | None = None,
    progress: Callable[[str], None] | None = None,
) -> Solution:
    """The minimum-time line, speed and accelerations on ``road`` for ``rider``, from the
    QSS guess or ``warm_start`` (a previous Solution, or any profile with the same arrays).
    ``progress`` receives a line per window of a long course."""
    exact = (envelope or Envelope.for_rider(rider)).with_rider(rider)
    env = exact.rounded(options.corner_rounding_deg)
    s = node_grid(road, options)
    check_problem(road, s, options, exact)
    if options.window_m is not None and s[-1] - s[0] > 4 * options.window_m:
        return _solve_in_windows(road, rider, options, exact, s, warm_start, progress)
    t_start = time.perf_counter()
    n_nodes = len(s)
    at = [road.interp(s, k) for k in ROAD_PARAMETERS]
    wl, wr, line, band = _lateral_bounds(road, s, options)
    if line is not None:
        options = replace(options, n0_m=float(line[0]), chi0_rad=None)
    inf = np.full(n_nodes, np.inf)
    lbx = np.concatenate(
        [-wr, np.full(n_nodes, -CHI_MAX_RAD), np.full(n_nodes, options.v_min_mps / V_SCALE), -inf, -inf]
    )
    ubx = np.concatenate(
        [wl, np.full(n_nodes, CHI_MAX_RAD), np.full(n_nodes, options.v_max_mps / V_SCALE), inf, inf]
    )
    for offset, value, scale in (
        (0, options.n0_m, 1.0),
        (n_nodes, options.chi0_rad, 1.0),
        (2 * n_nodes, options.v0_mps, V_SCALE),
        (n_nodes - 1, options.n_end_m, 1.0),
        (3 * n_nodes - 1, options.v_end_mps, V_SCALE),
    ):
        if value is not None:
            lbx[offset] = ubx[offset] = value / scale
    if line is not None:
        lbx[:n_nodes] = ubx[:n_nodes] = line
    n_def = 3 * (n_nodes - 1)
    lbg = np.concatenate([np.zeros(n_def), np.full(2 * n_nodes, -np.inf)])
    ubg = np.zeros(n_def + 2 * n_nodes)
    qss = _qss_guess(road, env, s, options, line, band)
    x0 = initial_guess(s, qss, warm_start)
    road_p = np.concatenate([*at, np.diff(s)])
    solver, parametric = _nlp(env, n_nodes, options, road_p)
    build_s = time.perf_counter() - t_start

    # ------------------------------------------------------------------ solve
    t0 = time.perf_counter()
    sol = solve(solver, x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **({"p": road_p} if parametric else {}))
    solve_s = time.perf_counter() - t0
    stats = solver.stats()

    # ------------------------------------------------------------------ sample
    xs = np.array(sol["x"]).ravel().reshape(5, n_nodes)
    n_opt, chi_opt, v_opt = xs[0], xs[1], xs[2] * V_SCALE
    ax_opt, ay_opt = xs[3] * A_SCALE, xs[4] * A_SCALE
    return Solution.from_states(
        road=road,
        rider=rider,
        envelope=env,
        s_m=s,
        n_m=n_opt,
        chi_rad=chi_opt,
        v_mps=v_opt,
        ax_mps2=ax_opt,
        ay_mps2=ay_opt,
        margin_mps2=options.gg_margin_mps2,
        status=stats["return_status"],
        converged=bool(stats["success"]),
        iterations=int(stats["iter_count"]),
        solve_wall_s=solve_s,
        build_wall_s=build_s,
        objective_s=float(sol["f"]),
        qss_time_s=qss.time_s,
    )


#: The road at a node, as the NLP reads it (:data:`descent_env.physics.dynamics.ROAD_POINT`).
ROAD_PARAMETERS = dyn.ROAD_POINT


def node_dynamics(n, chi, v, ax, ay, p_node):
    """The state equations (d/ds of n, χ, v, t) and the loads (g_x, g_y, g_z, a_z) at a
    node, as CasADi expressions of the state, the controls and the node's road
    ``p_node`` (:data:`ROAD_PARAMETERS`): the shared formulas of :mod:`descent_env.physics.dynamics`."""
    pitch, bank, ox, oy, oz, dox, doz = (p_node[k] for k in range(len(ROAD_PARAMETERS)))
    c, sn = ca.cos(chi), ca.sin(chi)
    rho, ce, se = dyn.contact_sc(n, ox, oz)  # (the cores directly: each shared term built once)
    rates = dyn.state_derivatives_sc(c, sn, v, ax, ay, ox, oz, rho, ce, se)
    gravity = dyn.gravity_driving_sc(ca.sin(pitch), ca.cos(pitch), ca.sin(bank), ca.cos(bank), c, sn, ce, se)
    return rates, (*gravity, dyn.normal_acceleration_sc(n, c, sn, v, ox, oy, oz, dox, doz, rho))


_NLPS: dict[tuple, ca.Function] = {}


def _nlp(env: Envelope, n_nodes: int, options: OcpOptions, road: np.ndarray) -> tuple[ca.Function, bool]:
    """The NLP on ``n_nodes`` nodes for this envelope and rider, and whether it takes the
    road as its parameter p. One solve folds the road in as constants (an MX graph, quick
    to build); windows (``grid_s_m`` from :func:`_solve_in_windows`, all of one size) share
    one parametric SX NLP, built once (the last two kept)."""
    args = (n_nodes, options.gg_margin_mps2, options.control_rate_weight, options.max_iter, options.tol,
            options.verbose)  # fmt: skip
    if options.window_m is not None or options.grid_s_m is None:  # not a window
        return _build_nlp(env, *args, ca.DM(road)), False
    key = (hashlib.sha1(env.coef.tobytes()).hexdigest(), env.rider, *args)
    if key not in _NLPS:
        if len(_NLPS) >= 2:
            _NLPS.pop(next(iter(_NLPS)))
        _NLPS[key] = _build_nlp(env, *args, ca.SX.sym("p", len(road)))
    return _NLPS[key], True


def parametric_nlp(
    envelope: Envelope, n_nodes: int, margin_mps2: float, max_iter: int, tol: float,
    ipopt: dict | None = None, rate_weight: float = OcpOptions.control_rate_weight,
) -> ca.Function:  # fmt: skip
    """The OCP on ``n_nodes`` nodes as one parametric NLP, built once and solved many times
    (the MPC's horizon): x = (n, χ, v/V_SCALE, a_x/g, a_y/g), each over the nodes; p = the
    road (each of :data:`ROAD_PARAMETERS` over the nodes, then the node spacings); g = the
    defects of n, χ and v² per interval, then the envelope's shape and power gauges per
    node (≤ 0). The start, end and lateral bounds are the solver's lbx/ubx."""
    return _build_nlp(envelope, n_nodes, margin_mps2, rate_weight, max_iter, tol, False,
                      ca.SX.sym("p", (len(ROAD_PARAMETERS) + 1) * n_nodes - 1), ipopt)  # fmt: skip


def _build_nlp(env: Envelope, n_nodes: int, margin_mps2: float, rate_weight: float, max_iter: int, tol: float,
               verbose: bool, p: ca.SX | ca.DM, ipopt: dict | None = None) -> ca.Function:  # fmt: skip
    """The NLP on ``n_nodes`` nodes on the road p = (:data:`ROAD_PARAMETERS` at the nodes,
    the node spacings): numbers, or a symbol (then the NLP's parameter).

    One node's state equations and envelope constraints are a small function, mapped over
    the nodes. With numbers (one solve) the NLP is an MX graph of that map: CasADi derives
    the small function once, so building 1,000 nodes takes 0.1 s instead of 1.9 s, for
    IPOPT evaluations about 1.7 times slower (l218-like: 1.4 s in all instead of 2.7 s).
    With a symbol (windows: built once, solved many times) the map is inlined into SX,
    slower to build and fastest to evaluate. ``ipopt``: more IPOPT options (e.g. the MPC's
    warm start)."""
    x5, p_node = ca.SX.sym("x", 5), ca.SX.sym("p", len(ROAD_PARAMETERS))
    n, chi, v, ax, ay = x5[0], x5[1], x5[2] * V_SCALE, x5[3] * A_SCALE, x5[4] * A_SCALE
    (dn, dchi, dv, dt), (gx, gy, gz, az) = node_dynamics(n, chi, v, ax, ay, p_node)
    g_shape, g_power = env.casadi_function(margin_mps2)(ax, ay, v, gx, gy, gz, az)
    node = ca.Function(
        "node",
        [x5, p_node],
        [ca.vertcat(dn, dchi, dv / V_SCALE, dt), ca.vertcat(g_shape, g_power)],
        {"cse": True},
    )

    sym = ca.SX if isinstance(p, ca.SX) else ca.MX
    k = len(ROAD_PARAMETERS)
    x = sym.sym("x", 5 * n_nodes)  # n, χ, v/V_SCALE, a_x/g, a_y/g: each over all nodes
    states = ca.reshape(x, n_nodes, 5).T  # (5, nodes)
    road = ca.reshape(p[: k * n_nodes], n_nodes, k).T
    h = ca.reshape(p[k * n_nodes :], 1, n_nodes - 1)
    rates, g_gg = node.map(n_nodes, "thread", 2)(states, road)

    def trapezoid(f):  # rows of f (k, nodes) integrated over each interval: (k, nodes − 1)
        return 0.5 * ca.repmat(h, f.shape[0], 1) * (f[:, :-1] + f[:, 1:])

    # n and χ by the trapezoidal rule; the speed as v² (d(v²)/ds = 2 v dv/ds = 2 a_x ρ / cos χ
    # has no 1/v: near v = 0 the rule on dv/ds = a_x / ṡ would let v jump, 0.1 → 40 m/s in 2 m)
    v_scaled = states[2, :]
    energy_rate = 2 * v_scaled * rates[2, :]  # d(v²)/ds in (V_SCALE)² per metre
    defects = ca.vertcat(
        states[0:2, 1:] - states[0:2, :-1] - trapezoid(rates[0:2, :]),
        v_scaled[:, 1:] ** 2 - v_scaled[:, :-1] ** 2 - trapezoid(energy_rate),
    )
    total_time = ca.sum2(trapezoid(rates[3, :]))
    accel = states[3:5, :] * A_SCALE
    rate = ca.sumsqr(accel[:, 1:] - accel[:, :-1])
    return ca.nlpsol(
        "min_time",
        "ipopt",
        {
            "x": x,
            "f": total_time + rate_weight * rate,
            "g": ca.vertcat(ca.vec(defects.T), ca.vec(g_gg.T)),  # defects of n, χ, v²; then shape, power
            **({"p": p} if sym is ca.SX else {}),
        },
        {
            "ipopt.print_level": 5 if verbose else 0,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.max_iter": max_iter,
            "ipopt.tol": tol,
            "ipopt.mu_strategy": "adaptive",
            **{f"ipopt.{k}": value for k, value in (ipopt or {}).items()},
        },
    )


def _lateral_bounds(road: Road, s: np.ndarray, options: OcpOptions):
    """(w_l, w_r, fixed line, band) on the grid: the usable half-widths (less the lateral
    margin; the band's edges where a band is given) and the checked line and band."""
    wl = road.interp(s, "width_left_m") - options.lateral_margin_m
    wr = road.interp(s, "width_right_m") - options.lateral_margin_m
    line = fixed_line_on(s, options.fixed_line, wl, wr)
    band = line_band_on(s, options.line_band, wl, wr)
    if band is not None:
        wr, wl = -band[0], band[1]
    return wl, wr, line, band


def _qss_guess(road: Road, env: Envelope, s: np.ndarray, options: OcpOptions, line, band) -> QssProfile:
    """The QSS profile on the fixed line, the band's middle, or the centerline."""
    guess_line = line if band is None else 0.5 * (band[0] + band[1])
    return qss_profile(road, env, s, guess_line, options.v0_mps, options.gg_margin_mps2, options.v_max_mps)


def _solve_in_windows(
    road: Road, rider: RiderBike, options: OcpOptions, exact: Envelope, s: np.ndarray,
    warm_start: Solution | QssProfile | None, progress: Callable[[str], None] | None,
) -> Solution:  # fmt: skip
    """The course on grid ``s`` as a chain of overlapping windows (see OcpOptions.window_m),
    all of the same node count (one NLP built for all); ``exact`` the unrounded envelope."""
    if not 0 < options.window_overlap_m <= 0.5 * options.window_m:
        raise ValueError(
            f"OCP: window_overlap_m must be in (0, window_m / 2], got {options.window_overlap_m} "
            f"with window_m {options.window_m}"
        )
    env = exact.rounded(options.corner_rounding_deg)
    spacing = (s[-1] - s[0]) / (len(s) - 1)
    size = int(round((options.window_m + options.window_overlap_m) / spacing)) + 1  # nodes per window
    overlap = int(np.ceil(options.window_overlap_m / spacing))
    k_windows = int(np.ceil((len(s) - size) / (size - 1 - overlap))) + 1
    firsts = np.round(np.linspace(0, len(s) - size, k_windows)).astype(int)
    keys = ("n_m", "chi_rad", "v_mps", "ax_mps2", "ay_mps2")
    kept = {k: [] for k in keys}
    start = {"n0_m": options.n0_m, "chi0_rad": options.chi0_rad, "v0_mps": options.v0_mps}
    stats = {"iterations": 0, "solve_wall_s": 0.0, "build_wall_s": 0.0}
    status, converged, mismatch, previous = "Solve_Succeeded", True, [], None
    for k, a in enumerate(firsts):
        last = k == k_windows - 1
        ends = {} if last else {"v_end_mps": None, "n_end_m": None}
        opts = replace(options, grid_s_m=s[a : a + size], nodes=None, spacing_m=None, s_start_m=None,
                       s_end_m=None, window_m=None, corner_rounding_deg=0.0, **start, **ends)  # fmt: skip
        guess = warm_start
        if warm_start is None and previous is not None:  # the first half of the overlap, then QSS
            grid = opts.grid_s_m
            qss = _qss_guess(road, env, grid, opts, *_lateral_bounds(road, grid, opts)[2:])
            m = len(previous["s_m"]) // 2
            guess = SimpleNamespace(
                s_m=grid, **{key: np.concatenate([previous[key][:m], getattr(qss, key)[m:]]) for key in keys}
            )
        sol = solve_min_time(road, rider, opts, env, guess)
        for key in stats:
            stats[key] += getattr(sol, key)
        if progress is not None:
            progress(f"window {k + 1}/{k_windows} ({s[a]:.0f}-{sol.s_m[-1]:.0f} m): {sol.status}, "
                     f"{sol.iterations} iterations, {sol.solve_wall_s:.1f} s")  # fmt: skip
        if not sol.converged and converged:
            status = f"window {k + 1}/{k_windows} ({s[a]:.0f}-{sol.s_m[-1]:.0f} m): {sol.status}"
            converged = False
        if previous is not None:  # the previous window's overlap against this window, its first half
            s_prev = previous["s_m"][: len(previous["s_m"]) // 2]
            v_prev = previous["v_mps"][: len(s_prev)]
            mismatch.append(float(np.abs(v_prev - np.interp(s_prev, sol.s_m, sol.v_mps)).max()))
        j = size if last else firsts[k + 1] - a  # the handover node in this window
        for key in keys:
            kept[key].append(getattr(sol, key)[:j])
        previous = {key: getattr(sol, key)[j:] for key in ("s_m", *keys)}
        if not last:
            start = {"n0_m": sol.n_m[j], "chi0_rad": sol.chi_rad[j], "v0_mps": sol.v_mps[j]}
    _, _, line, band = _lateral_bounds(road, s, options)
    whole = Solution.from_states(
        road=road, rider=rider, envelope=env, s_m=s, **{k: np.concatenate(v) for k, v in kept.items()},
        margin_mps2=options.gg_margin_mps2, status=status, converged=converged, **stats,
        qss_time_s=_qss_guess(road, env, s, options, line, band).time_s,
    )  # fmt: skip
    whole.extra.update(windows=k_windows, window_overlap_dv_mps=mismatch)
    return whole


def _on_grid(s: np.ndarray, option: str, columns: tuple, fields: str) -> list[np.ndarray]:
    """An option given as columns (s_m, values...): checked (finite, one length, s
    increasing, covering the OCP's span) and the values interpolated onto the grid ``s``."""
    cols = [np.asarray(c, dtype=float) for c in columns]
    given = cols[0]
    if (
        given.ndim != 1
        or len(given) < 2
        or any(c.shape != given.shape or not np.isfinite(c).all() for c in cols)
        or (np.diff(given) <= 0).any()
    ):
        raise ValueError(f"OCP: {option} needs finite ({fields}) arrays of one length with increasing s")
    if given[0] > s[0] + 1e-6 or given[-1] < s[-1] - 1e-6:
        raise ValueError(
            f"OCP: {option} covers s = {given[0]:.1f}..{given[-1]:.1f} m, "
            f"not the OCP's {s[0]:.1f}..{s[-1]:.1f} m"
        )
    return [np.interp(s, given, c) for c in cols[1:]]


def fixed_line_on(
    s: np.ndarray, fixed: tuple[np.ndarray, np.ndarray] | None, wl: np.ndarray, wr: np.ndarray
) -> np.ndarray | None:
    """The fixed line on the grid; an error when it leaves the usable road."""
    if fixed is None:
        return None
    (n,) = _on_grid(s, "fixed_line", fixed, "s_m, n_m")
    off = (n > wl + 1e-6) | (n < -wr - 1e-6)  # 1 µm: a solver's line on the edge is on the road
    if off.any():
        i = int(np.argmax(off))
        raise ValueError(
            f"OCP: fixed_line leaves the usable road at s = {s[i]:.1f} m (n = {n[i]:.2f} m): infeasible"
        )
    return np.clip(n, -wr, wl)


def line_band_on(
    s: np.ndarray, band: tuple[np.ndarray, np.ndarray, np.ndarray] | None, wl: np.ndarray, wr: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    """The band (n_low, n_high) on the grid, cut to the usable road; an error where it
    misses the road or where n_low > n_high."""
    if band is None:
        return None
    lo, hi = _on_grid(s, "line_band", band, "s_m, n_low_m, n_high_m")
    if (np.asarray(band[1], dtype=float) > np.asarray(band[2], dtype=float)).any():
        raise ValueError("OCP: line_band needs n_low_m <= n_high_m")
    low, high = np.maximum(lo, -wr), np.minimum(hi, wl)
    if (low > high).any():
        i = int(np.argmax(low > high))
        raise ValueError(f"OCP: line_band misses the usable road at s = {s[i]:.1f} m: infeasible")
    return low, high


def initial_guess(s: np.ndarray, qss: QssProfile, warm: Solution | QssProfile | None) -> np.ndarray:
    """Scaled x0: a previous solution (interpolated onto this grid), else the QSS profile
    on the centerline (or the fixed line)."""
    keys = ("n_m", "chi_rad", "v_mps", "ax_mps2", "ay_mps2")
    if warm is not None:
        n, chi, v, ax, ay = (np.interp(s, warm.s_m, getattr(warm, k)) for k in keys)
    else:
        n, chi, v, ax, ay = (getattr(qss, k) for k in keys)
    return np.concatenate([n, chi, v / V_SCALE, ax / A_SCALE, ay / A_SCALE])


def refine_grid(
    sol: Solution, max_dv_mps: float = 0.3, max_da_mps2: float = 0.5, max_dchi_rad: float = 0.03
) -> np.ndarray:
    """Mesh refinement (thesis §5.5.4): the solution's nodes, with a node added in the
    middle of every interval where v, a_x, a_y or χ change by more than the limits."""
    fast = (
        (np.abs(np.diff(sol.v_mps)) > max_dv_mps)
        | (np.abs(np.diff(sol.ax_mps2)) > max_da_mps2)
        | (np.abs(np.diff(sol.ay_mps2)) > max_da_mps2)
        | (np.abs(np.diff(sol.chi_rad)) > max_dchi_rad)
    )
    mids = 0.5 * (sol.s_m[1:] + sol.s_m[:-1])[fast]
    return np.sort(np.concatenate([sol.s_m, mids]))


def solve_refined(
    road: Road,
    rider: RiderBike,
    options: OcpOptions = OcpOptions(),
    envelope: Envelope | None = None,
    rounds: int = 2,
    progress: Callable[[str], None] | None = None,
) -> list[Solution]:
    """Solve, then ``rounds`` times refine the mesh where the solution changes fast and
    re-solve from the previous solution. Returns every round's Solution."""
    env = (envelope or Envelope.for_rider(rider)).with_rider(rider)
    sols = [solve_min_time(road, rider, options, env, progress=progress)]
    for _ in range(rounds):
        grid = refine_grid(sols[-1])
        if len(grid) == sols[-1].nodes:
            break
        sols.append(
            solve_min_time(
                road,
                rider,
                replace(options, grid_s_m=grid, nodes=None, spacing_m=None),
                env,
                sols[-1],
                progress,
            )
        )
    return sols


def multi_start(
    road: Road, rider: RiderBike, options: OcpOptions = OcpOptions(), envelope: Envelope | None = None,
    rel_tol: float = 1e-4,
) -> dict[str, object]:  # fmt: skip
    """The global-optimality check of thesis app. F: solve from different initial guesses
    (the QSS profile on the centerline and on lines shifted to either side, and at 80 %
    of its speed) and report whether the optima agree within ``rel_tol``."""
    env = (envelope or Envelope.for_rider(rider)).with_rider(rider)
    base = solve_min_time(road, rider, options, env)
    s = base.s_m
    wl = road.interp(s, "width_left_m") - options.lateral_margin_m
    wr = road.interp(s, "width_right_m") - options.lateral_margin_m
    guesses = {
        label: qss_profile(road, env, s, n, options.v0_mps, options.gg_margin_mps2, options.v_max_mps)
        for label, n in (("left QSS", 0.5 * wl), ("right QSS", -0.5 * wr), ("80 % speed", None))
    }
    slow = guesses["80 % speed"]
    guesses["80 % speed"] = replace(
        slow, v_mps=0.8 * slow.v_mps, ax_mps2=0.64 * slow.ax_mps2, ay_mps2=0.64 * slow.ay_mps2
    )
    times = {"centerline QSS": base.time_s}
    converged = {"centerline QSS": base.converged}
    for label, guess in guesses.items():
        sol = solve_min_time(road, rider, options, env, guess)
        times[label], converged[label] = sol.time_s, sol.converged
    ok = [t for label, t in times.items() if converged[label]]
    spread = (max(ok) - min(ok)) / min(ok) if ok else float("nan")
    return {
        "times_s": times,
        "converged": converged,
        "relative_spread": spread,
        "agree": bool(ok) and spread <= rel_tol,
    }
