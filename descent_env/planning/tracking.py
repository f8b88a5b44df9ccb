"""Tracking a planned line: the feedback law of the replay and the line controller, for N
riders at once (the residual env adds its agent's corrections to it)."""

from __future__ import annotations

import numpy as np

#: The plan's columns, as :func:`plan_columns` stacks them.
PLAN_FIELDS = ("n_m", "chi_rad", "v_mps", "ax_mps2", "ay_mps2")
K_V, K_N, K_CHI = 1.0, 0.2, 0.8  # 1/s on speed, 1/m on offset, on heading (light, as the replay's)


def plan_columns(plan) -> np.ndarray:
    """(nodes, 5) of a plan (an ``ocp.solution.Solution``, a ``qss.QssProfile``)."""
    return np.column_stack([np.asarray(getattr(plan, f), dtype=float) for f in PLAN_FIELDS])


def tracking_accel(
    s_grid: np.ndarray, plan: np.ndarray, at_m: np.ndarray, y: np.ndarray, n_target: np.ndarray | None = None,
    states_at_m: np.ndarray | None = None,
) -> np.ndarray:  # fmt: skip
    """(a_x, a_y) in m/s², (N, 2), of riders in states y (N, 4) = (n, χ, v, t) holding the
    plan's controls at ``at_m`` (N,): a_x* + k_v (v* − v) and a_y* + v² k_χ ((χ* − k_n
    (n − n*)) − χ) (from dχ/ds ≈ a_y/v² − Ω_z, dn/ds ≈ χ). ``n_target``: the offsets to
    steer to at the grid nodes (default the plan's own); ``states_at_m``: where the plan's
    states are read (default ``at_m``; the MPC reads them where the rider is, its plan
    starting from the rider's state)."""

    def row(at: np.ndarray) -> np.ndarray:  # the plan at ``at`` (np.interp, row-wise)
        i = np.clip(np.searchsorted(s_grid, at, side="right") - 1, 0, len(s_grid) - 2)
        w = np.clip((at - s_grid[i]) / (s_grid[i + 1] - s_grid[i]), 0.0, 1.0)[:, None]
        return ((1 - w) * plan[i] + w * plan[i + 1]).T

    n_t, chi_t, v_t, ax_t, ay_t = row(at_m)
    if states_at_m is not None:
        n_t, chi_t, v_t = row(states_at_m)[:3]
    if n_target is not None:
        n_t = np.interp(at_m, s_grid, n_target)
    n, chi, v = y[:, 0], y[:, 1], y[:, 2]
    ax = ax_t + K_V * (v_t - v)
    ay = ay_t + v**2 * K_CHI * ((chi_t - K_N * (n - n_t)) - chi)
    return np.column_stack([ax, ay])
