"""The spatial state equations and the loads of the road on the rider (DESIGN §3).

Pure functions written once for both evaluators: ``xp`` is ``numpy`` in the env and
``casadi`` in the OCP (the functions use only ``sin cos`` and arithmetic, which both
share). States (n, χ, v), controls (a_x, a_y) in the driving frame D: the road frame
rotated by χ about its normal m.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np

from descent_env.params import GRAVITY_MPS2

Array = Any  # numpy array, float, or casadi SX/MX


def s_dot(v: Array, chi: Array, n: Array, omega_z: Array, xp: ModuleType = np) -> Array:
    """Progress rate along the centerline, ṡ = v cos χ / (1 − n Ω_z)  (m/s)."""
    return v * xp.cos(chi) / (1 - n * omega_z)


def state_derivatives(
    n: Array, chi: Array, v: Array, ax: Array, ay: Array, omega_z: Array, xp: ModuleType = np
) -> tuple[Array, Array, Array, Array]:
    """d/ds of (n, χ, v, t): DESIGN §3.

    dn/ds = v sin χ / ṡ,  dχ/ds = (a_y / v − Ω_z ṡ) / ṡ,  dv/ds = a_x / ṡ,  dt/ds = 1 / ṡ.
    """
    sd = s_dot(v, chi, n, omega_z, xp)
    return v * xp.sin(chi) / sd, (ay / v - omega_z * sd) / sd, ax / sd, 1 / sd


def normal_acceleration(
    v: Array, chi: Array, n: Array, omega_x: Array, omega_y: Array, omega_z: Array, xp: ModuleType = np
) -> Array:
    """a_z = v ṡ (Ω_x sin χ − Ω_y cos χ): the acceleration along the road normal that the
    surface imposes (> 0 in a sag, < 0 over a crest)  (m/s²)."""
    return v * s_dot(v, chi, n, omega_z, xp) * (omega_x * xp.sin(chi) - omega_y * xp.cos(chi))


def gravity_road(pitch: Array, bank: Array, xp: ModuleType = np, g: float = GRAVITY_MPS2):
    """Gravity in road axes: g·(sin ϑ, −sin γ cos ϑ, −cos γ cos ϑ)  (m/s²)."""
    return (
        g * xp.sin(pitch),
        -g * xp.sin(bank) * xp.cos(pitch),
        -g * xp.cos(bank) * xp.cos(pitch),
    )


def gravity_driving(pitch: Array, bank: Array, chi: Array, xp: ModuleType = np, g: float = GRAVITY_MPS2):
    """Gravity in the driving frame D (road axes rotated by χ about the normal)."""
    gx, gy, gz = gravity_road(pitch, bank, xp, g)
    c, s = xp.cos(chi), xp.sin(chi)
    return c * gx + s * gy, -s * gx + c * gy, gz
