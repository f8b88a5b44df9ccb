"""Controllers without learning or optimal control: follow the centerline at a cautious
speed target; or ride the road's minimum-curvature line at its quasi-steady speed."""

from __future__ import annotations

import numpy as np

from descent_env.controllers.replay import ReplayController
from descent_env.env import LINE_MARGIN_MPS2, DescentEnv, line_plan, require_scaled_actions, scaled_action
from descent_env.physics.loads import Loads
from descent_env.physics.params import GRAVITY_MPS2


class CenterlineController:
    """Speed target from the curvature ahead (lateral at ``grip_share`` of μg, braking at
    ``brake_mps2``), tracked with the target's own deceleration plus k_v (v* − v), and a
    lateral law that steers back to the centerline:
    a_y = v² (Ω_z + k_χ (χ_d − χ)), χ_d = −k_n n (from dχ/ds ≈ a_y/v² − Ω_z, dn/ds ≈ χ).
    The speed target is planned on the env's map (``env.map_road``: a survey when the env
    has noisy road data), anew after a reset onto a new map; the steering feels the road
    under the wheels."""

    def __init__(self, env: DescentEnv, grip_share: float = 0.6, brake_mps2: float = 2.5,
                 k_n: float = 0.15, k_chi: float = 0.6, k_v: float = 2.0) -> None:  # fmt: skip
        require_scaled_actions(env.config, "CenterlineController")
        self.env, self.grip_share, self.brake_mps2 = env, grip_share, brake_mps2
        self.k_n, self.k_chi, self.k_v = k_n, k_chi, k_v
        self._road = None
        self.reset()

    def reset(self) -> None:
        """Plan the speed target on the env's map when it is a new one (procedural roads)."""
        road = self.env.map_road
        if road is self._road:
            return
        self._road = road
        mu_g = self.env.config.rider.mu * GRAVITY_MPS2
        k = np.maximum(np.abs(road.omega_z), 1e-4)
        v_curve = np.minimum(np.sqrt(self.grip_share * mu_g / k), 30.0)
        # the fastest speed from which the curves ahead can still be reached braking at brake_mps2
        v2 = v_curve**2
        ds = road.spacing_m
        for i in range(len(v2) - 2, -1, -1):
            v2[i] = min(v2[i], v2[i + 1] + 2 * self.brake_mps2 * ds)
        self.v_target = np.sqrt(v2)

    def __call__(self, obs: np.ndarray | None = None) -> np.ndarray:
        env = self.env
        n, chi, v, _ = env.state
        s = env.s_m
        oz = env.road.interp(s, "omega_z")
        target = float(np.interp(s, env.road.s_m, self.v_target))
        ahead = float(np.interp(s + env.config.ds_m, env.road.s_m, self.v_target))
        feedforward = (ahead**2 - target**2) / (2 * env.config.ds_m)  # the target's own deceleration
        chi_d = -self.k_n * n
        ay = v**2 * (oz + self.k_chi * (chi_d - chi))
        # ask only for the a_x the envelope allows beside this a_y (80 % of it), so that the
        # clip never has to trade the lateral acceleration away
        cfg = env.config
        loads = Loads.at(env.road, s, n, chi, v)
        cx, cy = (float(c) for c in env.envelope.center_accel(loads))
        up, down = (
            float(r)
            for r in env.envelope.radius(np.array([np.pi / 2, -np.pi / 2]), loads, cfg.gg_margin_mps2)
        )
        ax = float(np.clip(feedforward + self.k_v * (target - v), cx - 0.8 * down, cx + 0.8 * up))
        return np.clip(scaled_action(cfg, ax, ay), -1, 1).astype(np.float32)


class LineController:
    """The map's minimum-curvature line (:func:`~descent_env.planning.line.min_curvature_line`,
    :data:`~descent_env.env.LINE_INSET_M` plus the env's lateral margin inside the edges)
    at its quasi-steady speed from the env's start speed, with the env's g-g margin plus
    ``margin_mps2`` (:func:`~descent_env.env.line_plan`), replayed with the replay's
    feedback (:class:`~descent_env.controllers.replay.ReplayController`): what a rider who reads the
    road and rides each bend at the limit of a steady turn does, without optimising the
    dynamics (the base of the residual env, ``EnvConfig.residual_line_scale``). Planned for
    the configured rider on each new map (procedural roads)."""

    def __init__(self, env: DescentEnv, margin_mps2: float = LINE_MARGIN_MPS2) -> None:
        if margin_mps2 < 0:
            raise ValueError(f"LineController: margin_mps2 must be >= 0, got {margin_mps2}")
        require_scaled_actions(env.config, "LineController")
        self.env, self.margin_mps2 = env, margin_mps2
        self._road = None
        self.reset()

    def reset(self) -> None:
        env = self.env
        if env.map_road is not self._road:
            self._road = env.map_road
            self.plan = line_plan(env.map_road, env.base_envelope, env.config, self.margin_mps2)[0]
            self._inner = ReplayController(env, self.plan)

    def __call__(self, obs: np.ndarray | None = None) -> np.ndarray:
        return self._inner(obs)


def run_episode(env: DescentEnv, controller, seed: int | None = None) -> dict[str, float | bool]:
    """Roll one episode out; its time, return and how it ended."""
    obs, _ = env.reset(seed=seed)
    total, info, steps = 0.0, {}, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(controller(obs))
        total += reward
        steps += 1
        if terminated or truncated:
            break
    return {"return": total, "time_s": info["t_s"], "finished": info["finished"], "crashed": info["crashed"],
            "stalled": info["stalled"], "steps": steps}  # fmt: skip
