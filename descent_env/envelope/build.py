"""Build the g-g database from the steady-motion NLP in reduced coordinates (DESIGN §4).

Every equation of the model contains the accelerations and gravity only as
f = a − g_D, and every constraint but the power limit is homogeneous in the forces. With
the total tyre force T = m(a − g_D) + (F_d, 0, 0) and the total normal load
N = m(a_z − g_Dz), the feasible set of τ = (T_x, T_y) / N is one fixed shape per bike and
μ. The power limit cuts it along a straight line: when τ_x ≥ 0 the best split leaves the
front wheel free (X_f = 0, any front force only uses front grip), so X_r = T_x and
X_r v ≤ P_max is τ_x ≤ π = P_max / (v N); when braking (τ_x < 0) it never binds. The
roll limit while pedalling cuts {τ_x > 0, |τ_y| > tan φ_max} (tan φ = τ_y, the lean that
balances the side force) and belongs to the shape.

So the database is the shape alone: its boundary radius ρ(β) around an interior point c
(a moderate braking state, inside for every μ, so that P_max = 0, whose edge passes
through τ = 0, is no special case), on a uniform grid of directions β, for a grid of μ.
It is solved with the same model as :mod:`descent_env.envelope.model`, on the flat
(g_D = (0, 0, −g), no drag, no power limit), where τ = a / g. All directions of one μ and
one case go into one NLP of independent blocks; the case conditions (equal engagement
when braking, the roll limit while pedalling) are softened by slacks with an exact
penalty, and a block whose slack stays positive has no point in that case.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from descent_env.envelope.model import tyre_equations
from descent_env.envelope.query import table_digest
from descent_env.paths import cache_root
from descent_env.physics.params import RiderBike
from descent_env.solvers import solve

TABLE_VERSION = 2  # 2: the table carries the SHA-256 of its numbers
N_DIRECTIONS = 2880  # 0.125°: the spline rounds the shape's corners within 1e-3
MU_GRID = tuple(np.round(np.arange(0.20, 1.401, 0.10), 4))
_CHUNK = 180  # directions per batched NLP (IPOPT's time grows faster than linearly)


def mu_grid_for(rider: RiderBike) -> tuple[float, ...]:
    """The default μ grid with the rider's own μ added, so that it is exact."""
    if not (MU_GRID[0] <= rider.mu <= MU_GRID[-1]):
        raise ValueError(
            f"RiderBike.mu: {rider.mu} lies outside the table's μ range [{MU_GRID[0]}, {MU_GRID[-1]}]"
        )
    return tuple(sorted(set(MU_GRID) | {round(float(rider.mu), 6)}))


_PENALTY = 1e3
_SLACK_TOL = 1e-7


def shape_params(rider: RiderBike) -> dict[str, object]:
    """The parameters the τ-shape depends on (mass, drag and power enter only through
    the mapping to accelerations)."""
    return {
        "com_height_m": rider.com_height_m,
        "wheelbase_m": rider.wheelbase_m,
        "com_to_rear_m": rider.com_to_rear_m,
        "braking": rider.braking,
        "roll_limit_rad": rider.roll_limit_rad,
    }


def table_key(rider: RiderBike, mu_grid: tuple[float, ...], n_directions: int) -> str:
    blob = json.dumps(
        {"v": TABLE_VERSION, "shape": shape_params(rider), "mu": list(mu_grid), "n": n_directions},
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def center_tau(rider: RiderBike, mu_min: float) -> tuple[float, float]:
    """The interior point c of the τ-shape, one for all μ ≥ ``mu_min``: upright braking
    at 30 % of the smaller of the friction (μ_min) and stoppie ((w − b) / h) limits."""
    return (-0.3 * min(mu_min, rider.com_to_front_m / rider.com_height_m), 0.0)


def _cases(rider: RiderBike) -> list[str]:
    roll = rider.roll_limit_rad is not None
    if rider.braking == "optimal":
        return ["pedal", "no-pedal"] if roll else ["free"]
    if rider.braking == "equal_engagement":
        return ["brake", "drive"]
    return ["pedal", "coast"] if roll else ["rear-no-brake"]


MAX_ITER = 500  # IPOPT iterations per batch


@lru_cache(maxsize=8)
def _batch_solver(case: str, k: int, max_iter: int) -> ca.Function:
    """K independent blocks: block i maximises ρ_i along direction β_i from c."""
    v = {name: ca.SX.sym(name, k) for name in ("xr", "yr", "nr", "xf", "yf", "nf", "phi", "rho", "s")}
    p = ca.SX.sym("p", 7 + 2 * k)  # h, w, b, mu, c_x, c_y, φ_max, sin β (K), cos β (K)
    h, w, b, mu, cx, cy, phimax = (p[i] for i in range(7))
    sin_b, cos_b = p[7 : 7 + k], p[7 + k :]
    xr, yr, nr, xf, yf, nf, phi, rho, s = (
        v[n] for n in ("xr", "yr", "nr", "xf", "yf", "nf", "phi", "rho", "s")
    )
    # forces over N: the tyres supply τ = c + ρ (sin β, cos β) and a unit normal load
    eq, ineq = tyre_equations(
        xr, yr, nr, xf, yf, nf, phi, cx + rho * sin_b, cy + rho * cos_b, 1.0, h, w, b, mu
    )
    # case conditions, softened: each <= s (or |.| <= s)
    if case == "pedal":
        ineq += [-xr - s, phi**2 - phimax**2 - s]
    elif case == "no-pedal":
        ineq += [xr - s]
    elif case == "brake":
        ineq += [xr - s, xr * nf - xf * nr - s, xf * nr - xr * nf - s]
    elif case == "drive":
        ineq += [-xr - s, xf**2 - s, phi**2 - phimax**2 - s]
    elif case == "coast":
        ineq += [xr**2 - s]
    elif case == "rear-no-brake":
        ineq += [-xr - s]
    elif case != "free":
        raise ValueError(case)
    x = ca.vertcat(*v.values())
    g = ca.vertcat(*eq, *ineq)
    nlp = {"x": x, "p": p, "f": ca.sum1(-rho + _PENALTY * s), "g": g}
    opts = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.tol": 1e-10,
        "ipopt.acceptable_tol": 1e-9,
        "ipopt.max_iter": max_iter,
        "ipopt.sb": "yes",
    }
    solver = ca.nlpsol(f"gg_table_{case.replace('-', '_')}", "ipopt", nlp, opts)
    solver.n_eq, solver.n_ineq = len(eq) * k, len(ineq) * k  # type: ignore[attr-defined]
    return solver


def solve_shape(
    rider: RiderBike, mu: float, beta: np.ndarray, c: tuple[float, float]
) -> tuple[np.ndarray, dict[str, str]]:
    """ρ(β) of the τ-shape for friction ``mu`` about c: the best feasible case per direction."""
    k = len(beta)
    phimax = rider.roll_limit_rad or 1.5  # 1.5 rad (86°): no roll limit
    p = np.concatenate(
        [
            [rider.com_height_m, rider.wheelbase_m, rider.com_to_rear_m, mu, c[0], c[1], phimax],
            np.sin(beta),
            np.cos(beta),
        ]
    )
    best = np.full(k, np.nan)
    statuses: dict[str, str] = {}
    for case in _cases(rider):
        solver = _batch_solver(case, k, MAX_ITER)
        nf0 = rider.front_load_share
        x0 = np.concatenate(
            [
                np.zeros(k),
                np.zeros(k),
                np.full(k, 1 - nf0),
                np.zeros(k),
                np.zeros(k),
                np.full(k, nf0),
                np.zeros(k),
                np.full(k, 0.05),
                np.full(k, 1.0),
            ]
        )
        lbx = np.concatenate(
            [np.full(k, -np.inf)] * 2
            + [np.zeros(k)]
            + [np.full(k, -np.inf)]
            + [np.full(k, -np.inf)]
            + [np.zeros(k)]
            + [np.full(k, -1.5)]
            + [np.zeros(k)]
            + [np.zeros(k)]
        )
        ubx = np.concatenate(
            [np.full(k, np.inf)] * 3
            + [np.zeros(k)]
            + [np.full(k, np.inf)] * 2
            + [np.full(k, 1.5)]
            + [np.full(k, np.inf)] * 2
        )
        lbg = np.concatenate([np.zeros(solver.n_eq), np.full(solver.n_ineq, -np.inf)])
        ubg = np.zeros(solver.n_eq + solver.n_ineq)
        sol = solve(solver, x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        stats = solver.stats()
        statuses[case] = stats["return_status"]
        if not stats["success"]:
            raise RuntimeError(
                f"g-g table: IPOPT did not converge for mu={mu}, case {case!r}: {stats['return_status']}"
            )
        xs = np.array(sol["x"]).ravel().reshape(9, k)
        rho, slack = xs[7], xs[8]
        ok = slack < _SLACK_TOL
        best = np.where(ok & ~(best >= rho), rho, best)
    if np.isnan(best).any():
        raise RuntimeError(
            f"g-g table: no feasible case for mu={mu} in {int(np.isnan(best).sum())} directions"
        )
    return best, statuses


def _ray_is_running() -> bool:
    """Whether this process is a Ray driver or worker (its gRPC threads make fork unsafe:
    a forked pool child waited for ever on a futex after a local Ray ran in-process)."""
    ray = sys.modules.get("ray")
    return ray is not None and bool(ray.is_initialized())


def build_table(
    rider: RiderBike,
    mu_grid: tuple[float, ...] | None = None,
    n_directions: int = N_DIRECTIONS,
    processes: int | None = None,
) -> dict[str, np.ndarray]:
    """Solve the shape for every μ of the grid (in ``processes`` worker processes,
    default one per core; in this process where Ray runs in it, whose threads a forked
    worker can hang on); the arrays of an envelope file. The default grid of μ is
    :func:`mu_grid_for` the rider."""
    t0 = time.perf_counter()
    mu_grid = mu_grid_for(rider) if mu_grid is None else tuple(mu_grid)
    beta = -np.pi + 2 * np.pi * np.arange(n_directions) / n_directions
    c = center_tau(rider, min(mu_grid))
    chunks = [beta[i : i + _CHUNK] for i in range(0, n_directions, _CHUNK)]
    jobs = [(rider, float(mu), chunk, c) for mu in mu_grid for chunk in chunks]
    workers = min(len(jobs), os.cpu_count() or 1) if processes is None else processes
    if workers > 1 and _ray_is_running():
        workers = 1  # a fork of a process with Ray's native threads can hang on their locks
    if workers > 1:
        import multiprocessing as mp

        # fork: workers inherit the imported modules (spawn would re-run a caller's script)
        with mp.get_context("fork").Pool(workers) as pool:
            results = pool.starmap(solve_shape, jobs, chunksize=max(1, len(jobs) // (4 * workers)))
    else:
        results = [solve_shape(*job) for job in jobs]
    rho = np.concatenate([row for row, _ in results]).reshape(len(mu_grid), n_directions)
    table = {
        "version": np.array(TABLE_VERSION),
        "shape_params": np.array(json.dumps(shape_params(rider), sort_keys=True)),
        "key": np.array(table_key(rider, mu_grid, n_directions)),
        "mu_grid": np.asarray(mu_grid, dtype=float),
        "beta_rad": beta,
        "center_tau": np.tile(c, (len(mu_grid), 1)),
        "rho_tau": rho,
        "build_s": np.array(time.perf_counter() - t0),
    }
    return {**table, "sha256": np.array(table_digest(table))}


def cache_dir() -> Path:
    """Where the g-g tables are cached (:func:`descent_env.paths.cache_root`)."""
    return cache_root() / "gg"
