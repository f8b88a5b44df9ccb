"""Replay an optimal solution's controls in the env, closed loop with a light feedback."""

from __future__ import annotations

import numpy as np

from descent_env.env import DescentEnv, require_scaled_actions, scaled_action
from descent_env.planning.tracking import plan_columns, tracking_accel


class ReplayController:
    """The controls of a solution (any object with ``s_m, n_m, chi_rad, v_mps, ax_mps2,
    ay_mps2`` arrays, e.g. an ``ocp.solution.Solution``) as functions of s, plus
    a_x += k_v (v* − v) and a_y += v² k_χ ((χ* − k_n (n − n*)) − χ)
    (:func:`descent_env.planning.tracking.tracking_accel`); ``feedback=False`` replays open loop.
    The optimum rides on the road's edges; the feedback aims ``inset_m`` inside them, since
    the env ends the episode a micrometre beyond."""

    def __init__(self, env: DescentEnv, solution, feedback: bool = True, inset_m: float = 0.05) -> None:
        require_scaled_actions(env.config, "ReplayController")
        self.env, self.sol, self.feedback = env, solution, feedback
        road, s = env.road, np.asarray(solution.s_m)
        self._s, self._plan = s, plan_columns(solution)
        self.n_target = np.clip(
            solution.n_m, -road.interp(s, "width_right_m") + inset_m, road.interp(s, "width_left_m") - inset_m
        )

    def __call__(self, obs: np.ndarray | None = None) -> np.ndarray:
        env = self.env
        at = np.array([env.s_m + 0.5 * env.config.ds_m])  # the controls held over the coming step
        if self.feedback:
            ax, ay = tracking_accel(self._s, self._plan, at, env.state[None, :], self.n_target)[0]
        else:
            ax, ay = (np.interp(at[0], self._s, self._plan[:, k]) for k in (3, 4))
        return scaled_action(env.config, ax, ay).astype(np.float32)
