"""The spatial state equations and the loads of the road on the rider: the exact
kinematics of a point moving on the ribbon surface (DESIGN §3, docs/PHYSICS.md).

The rider's contact point is P = c(s) + n l(s) on the ribbon. Its tangent plane at (s, n)
is spanned by ∂P/∂s = (1 − nΩ_z) t + nΩ_x m and ∂P/∂n = l (orthogonal), so the surface
frame there, S = (t̃, l, m̃), is the road frame turned about l by the tilt ε,
tan ε = nΩ_x / (1 − nΩ_z), and |∂P/∂s| = ρ = √((1 − nΩ_z)² + (nΩ_x)²) is the metric.
The driving frame D is S turned by the heading χ about m̃. The state v is the speed in
space, |Ṗ|: ṡ ρ = v cos χ, ṅ = v sin χ. The controls are the acceleration in D along the
velocity, a_x = v̇, and across it in the tangent plane, a_y = v (χ̇ + ω_S·m̃); the third
component, a_z = v (ω_S·t̃ sin χ − ω_S·l cos χ), is what the surface imposes, with ω_S the
angular velocity of S along the path: ṡ Ω turned by ε, less ε̇ about l (Lovato & Massaro's
3D quasi-steady method on Perantoni & Limebeer's ribbon; every term kept, none dropped).

Written once for every evaluator. Each equation is an arithmetic core (``*_sc``: only
+ − × ÷ and powers, so numpy arrays, CasADi expressions and the env's compiled numba
kernels, :mod:`descent_env.physics.kernels`, all evaluate the same source; the cores call no
other function, since numba compiles each alone), and a wrapper taking the angles, where
``xp`` is ``numpy`` in the env and ``casadi`` in the OCP. The road enters through its
angular velocity per metre Ω = (Ω_x, Ω_y, Ω_z), the derivatives Ω_x', Ω_z' (1/m²), pitch
and bank.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np

from descent_env.physics.params import GRAVITY_MPS2

Array = Any  # numpy array, float, or casadi SX/MX


def contact_sc(n: Array, omega_x: Array, omega_z: Array) -> tuple[Array, Array, Array]:
    """(ρ, cos ε, sin ε) at lateral offset n: the metric |∂P/∂s| = √((1 − nΩ_z)² + (nΩ_x)²)
    and the tilt of the surface about l against the centerline's frame."""
    a, b = 1 - n * omega_z, n * omega_x
    rho = (a * a + b * b) ** 0.5
    return rho, a / rho, b / rho


def state_derivatives_sc(
    cos_chi: Array, sin_chi: Array, v: Array, ax: Array, ay: Array, omega_x: Array, omega_z: Array,
    rho: Array, cos_eps: Array, sin_eps: Array,
) -> tuple[Array, Array, Array, Array]:  # fmt: skip
    """d/ds of (n, χ, v, t) with ṡ = v cos χ / ρ: dn/ds = v sin χ / ṡ, dχ/ds = a_y / (v ṡ)
    − (Ω_z cos ε − Ω_x sin ε) (the surface frame's yaw per metre), dv/ds = a_x / ṡ,
    dt/ds = 1 / ṡ."""
    sd = v * cos_chi / rho  # ṡ
    return v * sin_chi / sd, ay / (v * sd) - (omega_z * cos_eps - omega_x * sin_eps), ax / sd, 1 / sd


def normal_acceleration_sc(
    n: Array, cos_chi: Array, sin_chi: Array, v: Array, omega_x: Array, omega_y: Array, omega_z: Array,
    domega_x: Array, domega_z: Array, rho: Array,
) -> Array:  # fmt: skip
    """a_z = v (ω_x̃ sin χ − ω_y cos χ), the acceleration along the surface normal m̃ at the
    contact point (m/s²), with the surface frame's angular velocity ω_x̃ = ṡ Ω_x / ρ and
    ω_y = ṡ Ω_y − ε̇, where ε̇ = (ṅ Ω_x + n ṡ ((1 − nΩ_z) Ω_x' + n Ω_x Ω_z')) / ρ²."""
    sd, nd = v * cos_chi / rho, v * sin_chi  # ṡ, ṅ
    eps_dot = (nd * omega_x + n * sd * ((1 - n * omega_z) * domega_x + n * omega_x * domega_z)) / (rho * rho)
    return v * (sin_chi * sd * omega_x / rho - cos_chi * (sd * omega_y - eps_dot))


def gravity_driving_sc(
    sin_pitch: Array, cos_pitch: Array, sin_bank: Array, cos_bank: Array, cos_chi: Array, sin_chi: Array,
    cos_eps: Array, sin_eps: Array, g: float = GRAVITY_MPS2,
) -> tuple[Array, Array, Array]:  # fmt: skip
    """Gravity in the driving frame D: road axes g·(sin ϑ, −sin γ cos ϑ, −cos γ cos ϑ),
    turned by the tilt ε about l into the surface frame, then by χ about its normal."""
    bx, by, bz = g * sin_pitch, -g * sin_bank * cos_pitch, -g * cos_bank * cos_pitch
    sx, sz = cos_eps * bx + sin_eps * bz, cos_eps * bz - sin_eps * bx
    return cos_chi * sx + sin_chi * by, cos_chi * by - sin_chi * sx, sz


# ---------------------------------------------------------------------- wrappers (angles)
def s_dot(v: Array, chi: Array, n: Array, omega_x: Array, omega_z: Array, xp: ModuleType = np) -> Array:
    """Progress rate along the centerline, ṡ = v cos χ / ρ  (m/s)."""
    return v * xp.cos(chi) / contact_sc(n, omega_x, omega_z)[0]


def state_derivatives(
    n: Array, chi: Array, v: Array, ax: Array, ay: Array, omega_x: Array, omega_z: Array, xp: ModuleType = np
) -> tuple[Array, Array, Array, Array]:
    """d/ds of (n, χ, v, t): :func:`state_derivatives_sc`."""
    return state_derivatives_sc(xp.cos(chi), xp.sin(chi), v, ax, ay, omega_x, omega_z,
                                *contact_sc(n, omega_x, omega_z))  # fmt: skip


def normal_acceleration(
    v: Array, chi: Array, n: Array, omega_x: Array, omega_y: Array, omega_z: Array,
    domega_x: Array = 0.0, domega_z: Array = 0.0, xp: ModuleType = np,
) -> Array:  # fmt: skip
    """The acceleration along the surface normal that the ribbon imposes (> 0 in a sag,
    < 0 over a crest), m/s²: :func:`normal_acceleration_sc`."""
    rho = contact_sc(n, omega_x, omega_z)[0]
    c, sn = xp.cos(chi), xp.sin(chi)
    return normal_acceleration_sc(n, c, sn, v, omega_x, omega_y, omega_z, domega_x, domega_z, rho)


def gravity_road(pitch: Array, bank: Array, xp: ModuleType = np, g: float = GRAVITY_MPS2):
    """Gravity in road axes: g·(sin ϑ, −sin γ cos ϑ, −cos γ cos ϑ)  (m/s²)."""
    return gravity_driving_sc(xp.sin(pitch), xp.cos(pitch), xp.sin(bank), xp.cos(bank), 1.0, 0.0, 1.0, 0.0, g)


def gravity_driving(
    pitch: Array, bank: Array, chi: Array, n: Array = 0.0, omega_x: Array = 0.0, omega_z: Array = 0.0,
    xp: ModuleType = np, g: float = GRAVITY_MPS2,
) -> tuple[Array, Array, Array]:  # fmt: skip
    """Gravity in the driving frame D at offset n (the surface tilted by ε there)."""
    _, ce, se = contact_sc(n, omega_x, omega_z)
    return gravity_driving_sc(xp.sin(pitch), xp.cos(pitch), xp.sin(bank), xp.cos(bank), xp.cos(chi),
                              xp.sin(chi), ce, se, g)  # fmt: skip


def point_loads(
    n: Array, chi: Array, v: Array, pitch: Array, bank: Array, omega_x: Array, omega_y: Array, omega_z: Array,
    domega_x: Array, domega_z: Array, xp: ModuleType = np,
) -> tuple[Array, Array, Array, Array]:  # fmt: skip
    """(g_x, g_y, g_z, a_z) in D at the state (n, χ, v) on the road point given by its
    angles and rates: what the envelope is queried with (:class:`~descent_env.physics.loads.Loads`)."""
    c, sn = xp.cos(chi), xp.sin(chi)
    rho, ce, se = contact_sc(n, omega_x, omega_z)
    gx, gy, gz = gravity_driving_sc(xp.sin(pitch), xp.cos(pitch), xp.sin(bank), xp.cos(bank), c, sn, ce, se)
    return gx, gy, gz, normal_acceleration_sc(n, c, sn, v, omega_x, omega_y, omega_z, domega_x, domega_z, rho)


#: Road quantities (``Road`` attributes) that :func:`point_loads` and the state equations
#: read at a point, in the order :func:`road_point` returns them.
ROAD_POINT = ("pitch_rad", "bank_rad", "omega_x", "omega_y", "omega_z", "domega_x", "domega_z")


def road_point(road: Any, s: Array) -> tuple[np.ndarray, ...]:
    """The :data:`ROAD_POINT` quantities of ``road`` at arc lengths s (one cell lookup)."""
    return tuple(np.moveaxis(road.sample(s, ROAD_POINT), -1, 0))


def path_forces(road: Any, s, s_dot, s_ddot, n, n_dot, n_ddot) -> dict[str, np.ndarray]:
    """Inverse dynamics of a path (s(t), n(t)) on the ribbon: the model's state and the
    specific force the tyres supply, from the path's first and second time derivatives
    (arrays of one shape, SI units).

    Returns ``v_mps`` (speed in space), ``chi_rad`` (heading against the surface frame),
    ``ax_mps2``, ``ay_mps2``, ``az_mps2`` (the acceleration in the driving frame D),
    ``gx_mps2``, ``gy_mps2``, ``gz_mps2`` (gravity in D) and ``fx_mps2``, ``fy_mps2``,
    ``fz_mps2``: acceleration minus gravity, forward, left and along the surface normal —
    the force per unit mass of everything but gravity, i.e. the tyres with drag left out
    (the tyres' own longitudinal force adds the drag's ½ρC_dA v²/m to ``fx_mps2``). The
    forward model run backwards: a_x = v̇ and a_y from the state equation of χ
    (:func:`state_derivatives_sc` solved for a_y), a_z from :func:`normal_acceleration_sc`.
    """
    s, sd, sdd, n, nd, ndd = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in
                                                   (s, s_dot, s_ddot, n, n_dot, n_ddot)))  # fmt: skip
    pitch, bank, ox, oy, oz, dox, doz = road_point(road, s)
    rho, ce, se = contact_sc(n, ox, oz)
    # ρ̇ from ρ² = A² + B², A = 1 − nΩ_z, B = nΩ_x
    a_dot, b_dot = -nd * oz - n * doz * sd, nd * ox + n * dox * sd
    rho_dot = ((1 - n * oz) * a_dot + n * ox * b_dot) / rho
    u, u_dot = sd * rho, sdd * rho + sd * rho_dot  # the speed along t̃ and its rate
    v = np.hypot(u, nd)
    chi = np.arctan2(nd, u)
    v_dot = (u * u_dot + nd * ndd) / v
    chi_dot = (u * ndd - nd * u_dot) / (v * v)
    c, sn = np.cos(chi), np.sin(chi)
    yaw = -state_derivatives_sc(c, sn, v, 0.0, 0.0, ox, oz, rho, ce, se)[1]  # dχ/ds at a_y = 0
    ax, ay = v_dot, v * (chi_dot + sd * yaw)
    az = normal_acceleration_sc(n, c, sn, v, ox, oy, oz, dox, doz, rho)
    gx, gy, gz = gravity_driving_sc(np.sin(pitch), np.cos(pitch), np.sin(bank), np.cos(bank), c, sn, ce, se)
    return {
        "v_mps": v, "chi_rad": chi, "ax_mps2": ax, "ay_mps2": ay, "az_mps2": az,
        "gx_mps2": gx, "gy_mps2": gy, "gz_mps2": gz,
        "fx_mps2": ax - gx, "fy_mps2": ay - gy, "fz_mps2": az - gz,
    }  # fmt: skip
