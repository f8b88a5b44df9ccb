"""The steady-motion NLP of the g-g envelope (thesis ch. 3, app. C; DESIGN §4).

A rigid rider+bike: mass m at height h above the contact line, rear contact b behind the
CoM's foot point, front contact w − b ahead, roll angle φ free (CoM at y = h sin φ,
z = h cos φ in the driving frame D). Unknowns: the tyre forces (X, Y, N) at the rear and
front, φ, and the adherence radius r of the acceleration a = a₀ + r·(sin α, cos α).

    force balance   m a = F_r + F_f − (F_d, 0, 0) + m g_D          (3 equations)
    zero moment about the CoM, steady motion                        (3 equations)
    friction circles X² + Y² ≤ (μN)², N_r ≥ 0, N_f ≥ 0, X_f ≤ 0, X_r v ≤ P_max,
    the braking strategy, and the roll limit while pedalling.

The largest r is the envelope's boundary in direction α (measured from +a_y, the
thesis's convention). Conditional constraints (equal engagement *when braking*, the roll
limit *while pedalling*) are solved as separate cases whose best feasible r is the
answer. Forces are scaled by m g and r by g. This is the reference the database is
built from and checked against; it is slow (milliseconds a point) and readable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from descent_env.physics.loads import Loads
from descent_env.physics.params import GRAVITY_MPS2, RiderBike
from descent_env.solvers import solve

# parameter vector of the NLP, in this order
_P = ("h", "w", "b", "mu", "drag", "power", "gx", "gy", "gz", "az", "sin_a", "cos_a", "a0x", "a0y")
_X = ("xr", "yr", "nr", "xf", "yf", "nf", "phi", "r")
INF = 1e20


@dataclass(frozen=True)
class BoundaryPoint:
    """One solution of the NLP: the radius and the forces that realise it."""

    r_mps2: float
    success: bool
    status: str
    case: str
    forces_n: dict[str, float]
    roll_rad: float


def tyre_equations(xr, yr, nr, xf, yf, nf, phi, total_x, total_y, total_z, h, w, b, mu):
    """The model's equations for the tyre forces, any consistent force unit (CasADi).

    ``total_*`` are what the tyres must supply together: T_x = m(a_x − g_x) + F_d,
    T_y = m(a_y − g_y), N = m(a_z − g_z). Returns (equalities = 0, friction circles <= 0).
    """
    yg, zg = h * ca.sin(phi), h * ca.cos(phi)  # CoM above the contact line, leaning by φ
    equalities = [
        xr + xf - total_x,  # force balance x
        yr + yf - total_y,  # force balance y
        nr + nf - total_z,  # force balance z
        zg * (yr + yf) - yg * (nr + nf),  # moment about x (roll): lean balances the side force
        b * nr - (w - b) * nf - zg * (xr + xf),  # moment about y (pitch): load transfer
        (w - b) * yf - b * yr + yg * (xr + xf),  # moment about z (yaw)
    ]
    circles = [xr**2 + yr**2 - (mu * nr) ** 2, xf**2 + yf**2 - (mu * nf) ** 2]
    return equalities, circles


def _nlp(equal_engagement: bool) -> ca.Function:
    x = ca.SX.sym("x", len(_X))
    p = ca.SX.sym("p", len(_P))
    xr, yr, nr, xf, yf, nf, phi, r = (x[i] for i in range(len(_X)))
    h, w, b, mu, drag, power, gx, gy, gz, az, sin_a, cos_a, a0x, a0y = (p[i] for i in range(len(_P)))
    ax = a0x + r * sin_a  # accelerations in units of g
    ay = a0y + r * cos_a
    eq, circles = tyre_equations(xr, yr, nr, xf, yf, nf, phi, ax - gx + drag, ay - gy, az - gz, h, w, b, mu)
    g = [*eq, *circles, xr - power]  # power: X_r v <= P_max  (power = P_max / (m g v))
    if equal_engagement:
        g.append(xr * nf - xf * nr)  # X_r / N_r = X_f / N_f
    nlp = {"x": x, "p": p, "f": -r, "g": ca.vertcat(*g)}
    opts = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.tol": 1e-10,
        "ipopt.acceptable_tol": 1e-8,
        "ipopt.max_iter": 200,
        "ipopt.sb": "yes",
    }
    return ca.nlpsol("steady_motion", "ipopt", nlp, opts)


@lru_cache(maxsize=2)
def _solver(equal_engagement: bool) -> ca.Function:
    return _nlp(equal_engagement)


def _cases(rider: RiderBike) -> list[tuple[str, bool, dict[str, tuple[float, float]]]]:
    """(name, equal-engagement equality, variable bounds) of each case to solve."""
    roll = rider.roll_limit_rad
    pedal = {"xr": (0.0, INF), "phi": (-roll, roll)} if roll else {"xr": (0.0, INF)}
    if rider.braking == "optimal":
        return (
            [("free", False, {})]
            if roll is None
            else [("pedal", False, pedal), ("no-pedal", False, {"xr": (-INF, 0.0)})]
        )
    if rider.braking == "equal_engagement":
        return [("brake", True, {"xr": (-INF, 0.0)}), ("drive", False, {**pedal, "xf": (0.0, 0.0)})]
    # front_only: the rear never brakes
    if roll is None:
        return [("free", False, {"xr": (0.0, INF)})]
    return [("pedal", False, pedal), ("coast", False, {"xr": (0.0, 0.0)})]


def solve_boundary(
    rider: RiderBike, loads: Loads, alpha_rad: float, origin_mps2: tuple[float, float] = (0.0, 0.0)
) -> BoundaryPoint:
    """The envelope's boundary in direction α from ``origin_mps2`` = (a_x, a_y).

    Returns the best case's point; ``success`` is False (and r NaN) when no case
    converged to a feasible point, e.g. when the ray from the origin misses the envelope.
    """
    if not math.isfinite(alpha_rad):
        raise ValueError(f"solve_boundary: alpha_rad must be finite, got {alpha_rad}")
    loads = loads.validated("solve_boundary")
    g = GRAVITY_MPS2
    m = rider.mass_kg
    p = [
        rider.com_height_m,
        rider.wheelbase_m,
        rider.com_to_rear_m,
        rider.mu,
        rider.drag_n(loads.v_mps) / (m * g),
        rider.max_power_w / (m * g * loads.v_mps),
        loads.g_x / g,
        loads.g_y / g,
        loads.g_z / g,
        loads.a_z / g,
        math.sin(alpha_rad),
        math.cos(alpha_rad),
        origin_mps2[0] / g,
        origin_mps2[1] / g,
    ]
    loads = Loads(*(float(getattr(loads, k)) for k in ("v_mps", "g_x", "g_y", "g_z", "a_z")))
    n_static = (loads.a_z - loads.g_z) / g
    x0 = [
        0.0,
        0.0,
        n_static * (1 - rider.front_load_share),
        0.0,
        0.0,
        n_static * rider.front_load_share,
        0.0,
        0.1,
    ]
    best: BoundaryPoint | None = None
    statuses = []
    for case, ee, bounds in _cases(rider):
        lbx = [-INF, -INF, 0.0, -INF, -INF, 0.0, -1.5, 0.0]
        ubx = [INF, INF, INF, 0.0, INF, INF, 1.5, INF]
        for var, (lo, hi) in bounds.items():
            i = _X.index(var)
            lbx[i], ubx[i] = max(lbx[i], lo), min(ubx[i], hi)
        ng = 10 if ee else 9
        lbg = [0.0] * 6 + [-INF] * 3 + ([0.0] if ee else [])
        ubg = [0.0] * ng
        solver = _solver(ee)
        sol = solve(solver, x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        stats = solver.stats()
        status = stats["return_status"]
        statuses.append(f"{case}: {status}")
        if not stats["success"]:
            continue
        xs = np.array(sol["x"]).ravel()
        point = BoundaryPoint(
            r_mps2=float(xs[7] * g),
            success=True,
            status=status,
            case=case,
            forces_n={k: float(xs[i] * m * g) for i, k in enumerate(_X[:6])},
            roll_rad=float(xs[6]),
        )
        if best is None or point.r_mps2 > best.r_mps2:
            best = point
    if best is None:
        return BoundaryPoint(float("nan"), False, "; ".join(statuses), "none", {}, float("nan"))
    return best
