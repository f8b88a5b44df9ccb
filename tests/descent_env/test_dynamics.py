"""The shared state equations: known answers, and numpy = CasADi at random points."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from descent_env import dynamics as dyn


def test_straight_ahead_on_the_centerline() -> None:
    dn, dchi, dv, dt = dyn.state_derivatives(0.0, 0.0, 10.0, 2.0, 0.0, 0.0)
    assert (dn, dchi) == (0.0, 0.0)
    assert dv == pytest.approx(0.2) and dt == pytest.approx(0.1)


def test_steady_turn_on_the_centerline_of_an_arc() -> None:
    # riding the arc of radius R at speed v needs a_y = v²/R, and then χ stays 0
    v, radius = 12.0, 30.0
    _, dchi, _, _ = dyn.state_derivatives(0.0, 0.0, v, 0.0, v**2 / radius, 1 / radius)
    assert dchi == pytest.approx(0.0, abs=1e-15)
    # off the centerline by n, the progress rate scales by 1/(1 − nΩ_z)
    assert dyn.s_dot(v, 0.0, 3.0, 1 / radius) == pytest.approx(v * radius / (radius - 3.0))


def test_gravity_and_normal_acceleration() -> None:
    gx, gy, gz = dyn.gravity_road(np.arctan(0.1), 0.0)
    assert gx == pytest.approx(9.81 * 0.1 / np.sqrt(1.01))
    gx, gy, gz = dyn.gravity_driving(0.0, 0.1, np.pi / 2)  # bank pulls right; χ = 90° turns it backwards
    assert (gx, gy) == pytest.approx((-9.81 * np.sin(0.1), 0.0), abs=1e-12)
    # over a crest of pitch rate Ω_y the rider is lifted by v² Ω_y
    assert dyn.normal_acceleration(20.0, 0.0, 0.0, 0.0, 0.01, 0.0) == pytest.approx(-4.0)


def test_numpy_and_casadi_agree() -> None:
    rng = np.random.default_rng(3)
    sym = ca.SX.sym("x", 9)
    out = ca.vertcat(
        *dyn.state_derivatives(sym[0], sym[1], sym[2], sym[3], sym[4], sym[5], xp=ca),
        dyn.normal_acceleration(sym[2], sym[1], sym[0], sym[6], sym[7], sym[5], xp=ca),
        *dyn.gravity_driving(sym[6], sym[7], sym[1], xp=ca),
    )
    f = ca.Function("f", [sym], [out])
    for _ in range(50):
        x = rng.uniform([-3, -1, 2, -6, -8, -0.2, -0.3, -0.3, 0], [3, 1, 30, 3, 8, 0.2, 0.3, 0.3, 1])
        ref = np.array(
            [
                *dyn.state_derivatives(*x[:6]),
                dyn.normal_acceleration(x[2], x[1], x[0], x[6], x[7], x[5]),
                *dyn.gravity_driving(x[6], x[7], x[1]),
            ]
        )
        np.testing.assert_allclose(np.array(f(x)).ravel(), ref, rtol=1e-13, atol=1e-13)
