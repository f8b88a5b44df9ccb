"""The minimum-curvature line of a road: the lateral offset n(s) inside the road that
minimises ∫ κ² ds, κ ≈ Ω_z + n'' (the path's curvature to first order in n, DESIGN §3), a
quadratic programme (Heilmeier et al. 2019, "Minimum curvature trajectory planning and
control for an autonomous race car", Vehicle System Dynamics 58(10)), solved by IPOPT.

It is what a rider reads off the road before a bend (outside, apex, outside) without any
dynamics: on the bundled real roads the quasi-steady speed along it (from 10 m/s) is 4-6 %
slower than the OCP's minimum time, the centerline's 10-12 % (docs/BASELINES.md). The
env's line preview (``EnvConfig.line_preview``) and the line planner
(``heuristic.LineController``, the residual env's base) ride it.
"""

from __future__ import annotations

import numpy as np

from descent_env.road.ribbon import Road
from descent_env.solvers import solve

#: The share of the squared curvature per m² of offset that keeps the programme strictly
#: convex (on straights any straight line would do; this picks the centre).
_CENTRE_WEIGHT_PM4 = 1e-6


def min_curvature_line(road: Road, inset_m: float) -> np.ndarray:
    """n (m, left positive) at ``road.s_m`` of the minimum-curvature line staying ``inset_m``
    inside each edge (where the road is narrower than 2 × inset: on the centerline), along
    the road at both ends (n' = 0: not aimed across the road at the finish).
    Raises RuntimeError when IPOPT does not solve it."""
    import casadi as ca
    import scipy.sparse as sp

    if inset_m < 0:
        raise ValueError(f"min_curvature_line: inset_m must be >= 0, got {inset_m}")
    s, ds = road.s_m, road.spacing_m
    k = len(s)
    if k < 3:
        return np.zeros(k)
    d2 = sp.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(k - 2, k)) / ds**2  # n'' at inner nodes
    hessian = (d2.T @ d2 + _CENTRE_WEIGHT_PM4 * sp.identity(k)).tocsc()
    gradient = d2.T @ road.omega_z[1:-1]  # ½‖D n + Ω_z‖² = ½ nᵀDᵀD n + (DᵀΩ_z)ᵀ n + const
    hi = np.maximum(road.width_left_m - inset_m, 0.0)
    lo = np.minimum(inset_m - road.width_right_m, 0.0)
    h = ca.DM(ca.Sparsity(k, k, hessian.indptr.tolist(), hessian.indices.tolist()), hessian.data)
    n = ca.MX.sym("n", k)
    ends = ca.vertcat(n[1] - n[0], n[k - 1] - n[k - 2])  # along the road at both ends (χ = 0)
    solver = ca.nlpsol(
        "line", "ipopt", {"x": n, "f": 0.5 * ca.bilin(h, n, n) + ca.dot(ca.DM(gradient), n), "g": ends},
        {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-10}},
    )  # fmt: skip
    result = solve(solver, x0=0.0, lbx=lo, ubx=hi, lbg=0.0, ubg=0.0)
    status = solver.stats()["return_status"]
    if not solver.stats()["success"]:
        raise RuntimeError(f"min_curvature_line on {road.name}: IPOPT did not converge ({status})")
    return np.clip(np.asarray(result["x"]).ravel(), lo, hi)
