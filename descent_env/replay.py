"""Replay an optimal solution's controls in the env, closed loop with a light feedback."""

from __future__ import annotations

import numpy as np

from descent_env.env import DescentEnv


class ReplayController:
    """The controls of a solution (any object with ``s_m, n_m, chi_rad, v_mps, ax_mps2,
    ay_mps2`` arrays, e.g. an ``ocp.solution.Solution``) as functions of s, plus
    a_x += k_v (v* − v) and a_y += v² k_χ ((χ* − k_n (n − n*)) − χ); ``feedback=False``
    replays open loop. The optimum rides on the road's edges; the feedback aims
    ``inset_m`` inside them, since the env ends the episode a micrometre beyond."""

    def __init__(
        self, env: DescentEnv, solution, feedback: bool = True, k_v: float = 1.0, k_n: float = 0.2,
        k_chi: float = 0.8, inset_m: float = 0.05,
    ) -> None:  # fmt: skip
        self.env, self.sol, self.feedback = env, solution, feedback
        self.k_v, self.k_n, self.k_chi = k_v, k_n, k_chi
        road, s = env.road, np.asarray(solution.s_m)
        self.n_target = np.clip(
            solution.n_m, -road.interp(s, "width_right_m") + inset_m, road.interp(s, "width_left_m") - inset_m
        )

    def __call__(self, obs: np.ndarray | None = None) -> np.ndarray:
        env, sol = self.env, self.sol
        n, chi, v, _ = env._state
        s = env._s + 0.5 * env.config.ds_m  # the controls held over the coming step
        at = {
            k: float(np.interp(s, sol.s_m, getattr(sol, k)))
            for k in ("n_m", "chi_rad", "v_mps", "ax_mps2", "ay_mps2")
        }
        ax, ay = at["ax_mps2"], at["ay_mps2"]
        if self.feedback:
            ax += self.k_v * (at["v_mps"] - v)
            chi_d = at["chi_rad"] - self.k_n * (n - float(np.interp(s, sol.s_m, self.n_target)))
            ay += v**2 * self.k_chi * (chi_d - chi)
        cfg = env.config
        return np.array([ax / cfg.ax_scale_mps2, ay / cfg.ay_scale_mps2], dtype=np.float32)
