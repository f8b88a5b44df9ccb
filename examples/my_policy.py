"""A policy written outside the package, for ``descent bench evaluate examples/my_policy.py:policy``:
any function obs -> action. This one steers back to the centre and along the road, and
brakes towards a speed the bends of the next 30 m allow (the observation layout: the env's
class docstring)."""

import numpy as np


def policy(obs: np.ndarray) -> np.ndarray:
    lateral, heading, v = obs[0], obs[1], 20.0 * obs[2]
    curvature = max(abs(obs[8 + 5 * k]) for k in range(4)) / 20.0  # Ω_z at 0, 10, 20, 30 m
    v_safe = min(25.0, np.sqrt(4.0 / max(curvature, 1e-4)))
    ax = np.clip(0.4 * (v_safe - v), -1.0, 0.3)
    ay = np.clip(obs[8] * v * v / 20.0 / 14.0 - 1.5 * lateral - 2.0 * heading, -1.0, 1.0)
    return np.array([ax, ay])
