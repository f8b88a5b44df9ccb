"""The spatial state equations and the loads of the road on the rider (DESIGN §3).

Written once for every evaluator. Each equation is an arithmetic core of the angles'
sines and cosines (``*_sc``: only + − × ÷, so numpy arrays, CasADi expressions and the
env's compiled numba kernels, :mod:`descent_env.kernels`, all evaluate the same source),
and a wrapper taking the angles, where ``xp`` is ``numpy`` in the env and ``casadi`` in
the OCP. States (n, χ, v), controls (a_x, a_y) in the driving frame D: the road frame
rotated by χ about its normal m.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np

from descent_env.params import GRAVITY_MPS2

Array = Any  # numpy array, float, or casadi SX/MX


def s_dot_sc(v: Array, cos_chi: Array, n: Array, omega_z: Array) -> Array:
    """Progress rate along the centerline, ṡ = v cos χ / (1 − n Ω_z)  (m/s)."""
    return v * cos_chi / (1 - n * omega_z)


def state_derivatives_sc(
    n: Array, cos_chi: Array, sin_chi: Array, v: Array, ax: Array, ay: Array, omega_z: Array
) -> tuple[Array, Array, Array, Array]:
    """d/ds of (n, χ, v, t): dn/ds = v sin χ / ṡ, dχ/ds = (a_y / v − Ω_z ṡ) / ṡ,
    dv/ds = a_x / ṡ, dt/ds = 1 / ṡ."""
    sd = v * cos_chi / (1 - n * omega_z)  # ṡ (the cores call no other function: numba compiles each alone)
    return v * sin_chi / sd, (ay / v - omega_z * sd) / sd, ax / sd, 1 / sd


def normal_acceleration_sc(
    v: Array, cos_chi: Array, sin_chi: Array, n: Array, omega_x: Array, omega_y: Array, omega_z: Array
) -> Array:
    """a_z = v ṡ (Ω_x sin χ − Ω_y cos χ)  (m/s²)."""
    sd = v * cos_chi / (1 - n * omega_z)  # ṡ
    return v * sd * (omega_x * sin_chi - omega_y * cos_chi)


def gravity_driving_sc(
    sin_pitch: Array, cos_pitch: Array, sin_bank: Array, cos_bank: Array, cos_chi: Array, sin_chi: Array,
    g: float = GRAVITY_MPS2,
) -> tuple[Array, Array, Array]:  # fmt: skip
    """Gravity in the driving frame D: road axes g·(sin ϑ, −sin γ cos ϑ, −cos γ cos ϑ)
    rotated by χ about the normal."""
    gx, gy, gz = g * sin_pitch, -g * sin_bank * cos_pitch, -g * cos_bank * cos_pitch
    return cos_chi * gx + sin_chi * gy, -sin_chi * gx + cos_chi * gy, gz


def s_dot(v: Array, chi: Array, n: Array, omega_z: Array, xp: ModuleType = np) -> Array:
    """Progress rate along the centerline, ṡ = v cos χ / (1 − n Ω_z)  (m/s)."""
    return s_dot_sc(v, xp.cos(chi), n, omega_z)


def state_derivatives(
    n: Array, chi: Array, v: Array, ax: Array, ay: Array, omega_z: Array, xp: ModuleType = np
) -> tuple[Array, Array, Array, Array]:
    """d/ds of (n, χ, v, t): DESIGN §3 (:func:`state_derivatives_sc`)."""
    return state_derivatives_sc(n, xp.cos(chi), xp.sin(chi), v, ax, ay, omega_z)


def normal_acceleration(
    v: Array, chi: Array, n: Array, omega_x: Array, omega_y: Array, omega_z: Array, xp: ModuleType = np
) -> Array:
    """a_z = v ṡ (Ω_x sin χ − Ω_y cos χ): the acceleration along the road normal that the
    surface imposes (> 0 in a sag, < 0 over a crest)  (m/s²)."""
    return normal_acceleration_sc(v, xp.cos(chi), xp.sin(chi), n, omega_x, omega_y, omega_z)


def gravity_road(pitch: Array, bank: Array, xp: ModuleType = np, g: float = GRAVITY_MPS2):
    """Gravity in road axes: g·(sin ϑ, −sin γ cos ϑ, −cos γ cos ϑ)  (m/s²)."""
    return gravity_driving_sc(xp.sin(pitch), xp.cos(pitch), xp.sin(bank), xp.cos(bank), 1.0, 0.0, g)


def gravity_driving(pitch: Array, bank: Array, chi: Array, xp: ModuleType = np, g: float = GRAVITY_MPS2):
    """Gravity in the driving frame D (road axes rotated by χ about the normal)."""
    return gravity_driving_sc(xp.sin(pitch), xp.cos(pitch), xp.sin(bank), xp.cos(bank), xp.cos(chi),
                              xp.sin(chi), g)  # fmt: skip
