"""The shared kinematics against world coordinates, known answers, and numpy = CasADi.

The reference of the world-coordinate tests is :mod:`tests.descent_env.physics.twisted_ribbon`: an
analytic ribbon whose bank swings ±8° over 70 m and a rider weaving ±2.5 m across it at
13-25 m/s, differentiated numerically in world coordinates with its own frame. Every
evaluator is held to it: the inverse dynamics ``path_forces``, the env's compiled loads
and state equations, the OCP's node function and the QSS's line geometry.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from descent_env.env import road_args
from descent_env.physics import dynamics as dyn
from descent_env.physics import kernels
from descent_env.planning.qss import line_geometry
from ocp.min_time import ROAD_PARAMETERS, node_dynamics
from tests.descent_env.physics import twisted_ribbon as tr

T = np.linspace(0.2, 9.5, 60)
TOL = 1e-3  # relative to the largest component on the axis


@pytest.fixture(scope="module")
def ribbon():
    return tr.road()


@pytest.fixture(scope="module")
def world():
    return tr.world_reference(tr.Path(), T)


def assert_close(got, ref, what: str, rel: float = TOL) -> None:
    got, ref = np.asarray(got, dtype=float), np.asarray(ref, dtype=float)
    scale = max(np.abs(ref).max(), 1.0)
    err = np.abs(got - ref).max()
    assert err <= rel * scale, f"{what}: max error {err:.3g} against a scale of {scale:.3g}"


def test_the_reference_path_exercises_every_term(world) -> None:
    # bank and twist, weaving and turning at speed: the terms are each m/s², not µm/s²
    p = tr.Path()
    assert np.ptp(world["n"]) > 4.5 and np.abs(p.n(T, 1)).max() > 2.0
    assert 12 < world["v"].min() and world["v"].max() < 26
    assert np.abs(world["a"][:, 2] - 0.0).max() > 1.0


def test_path_forces_equal_world_coordinates(ribbon, world) -> None:
    p = tr.Path()
    got = dyn.path_forces(ribbon, p.s(T), p.s(T, 1), p.s(T, 2), p.n(T), p.n(T, 1), p.n(T, 2))
    assert_close(got["v_mps"], world["v"], "speed")
    assert_close(got["chi_rad"], world["chi"], "heading")
    f_ref = world["a"] - world["g"]
    for k, axis in enumerate("xyz"):
        assert_close(got[f"a{axis}_mps2"], world["a"][:, k], f"a_{axis}")
        assert_close(got[f"g{axis}_mps2"], world["g"][:, k], f"g_{axis}")
        assert_close(got[f"f{axis}_mps2"], f_ref[:, k], f"f_{axis}")
    # the done-when figure: at most 0.02 m/s² on every axis
    err = np.abs(np.column_stack([got[f"f{a}_mps2"] for a in "xyz"]) - f_ref).max()
    assert err < 0.02


def test_env_loads_and_state_equations_equal_world_coordinates(ribbon, world) -> None:
    table, geom = road_args(ribbon)
    s, n, chi, v = world["s"], world["n"], world["chi"], world["v"]
    loads = np.array([kernels._loads(s[k], n[k], chi[k], v[k], table, geom) for k in range(len(s))])
    assert_close(loads[:, :3], world["g"], "env gravity")
    assert_close(loads[:, 3], world["a"][:, 2], "env normal acceleration")
    rates = np.empty((len(s), 4))
    for k in range(len(s)):  # the controls the path needs, from world coordinates
        kernels._rates(s[k], np.array([n[k], chi[k], v[k], 0.0]), world["a"][k, 0], world["a"][k, 1], table,
                       geom, rates[k])  # fmt: skip
    for q, name in enumerate(("dn/ds", "dχ/ds", "dv/ds", "dt/ds")):
        assert_close(rates[:, q], world["d_ds"][:, q], f"env {name}", rel=2e-3)


def test_ocp_node_equals_world_coordinates(ribbon, world) -> None:
    x, p = ca.SX.sym("x", 5), ca.SX.sym("p", len(ROAD_PARAMETERS))
    rates, loads = node_dynamics(x[0], x[1], x[2], x[3], x[4], p)
    f = ca.Function("node", [x, p], [ca.vertcat(*rates), ca.vertcat(*loads)])
    s = world["s"]
    at = np.column_stack([ribbon.interp(s, k) for k in ROAD_PARAMETERS])
    states = np.column_stack([world["n"], world["chi"], world["v"], world["a"][:, 0], world["a"][:, 1]])
    out = [f(states[k], at[k]) for k in range(len(s))]
    rates = np.array([np.array(r).ravel() for r, _ in out])
    loads = np.array([np.array(g).ravel() for _, g in out])
    assert_close(loads[:, :3], world["g"], "OCP gravity")
    assert_close(loads[:, 3], world["a"][:, 2], "OCP normal acceleration")
    for q, name in enumerate(("dn/ds", "dχ/ds", "dv/ds", "dt/ds")):
        assert_close(rates[:, q], world["d_ds"][:, q], f"OCP {name}", rel=2e-3)


def test_qss_line_geometry_equals_world_coordinates(ribbon) -> None:
    def line(s):
        return 1.2 + 2.0 * np.sin(2 * np.pi * np.asarray(s) / 55.0)

    s = ribbon.s_m[(ribbon.s_m > 10) & (ribbon.s_m < 250)][::25]
    grid = ribbon.s_m
    geo = line_geometry(ribbon, grid, line(grid))
    ref = tr.line_reference(line, s)
    i = np.searchsorted(grid, s)
    assert_close(geo["kappa"][i], ref["kappa"], "lateral curvature")
    assert_close(geo["az_per_v2"][i], ref["az_per_v2"], "normal curvature")
    assert_close(geo["path_per_s"][i], ref["path_per_s"], "path length per metre of road")


def test_path_forces_invert_the_forward_model_on_a_real_road() -> None:
    """The forward model run backwards (a consistency check of two uses of one model; the
    physics is held to world coordinates above): ride redebus from controls with the state
    equations, then recover the controls and loads from the path s(t), n(t) alone."""
    from scipy.integrate import solve_ivp

    from descent_env.physics.loads import Loads
    from descent_env.road.bundled import load_road

    road = load_road("redebus")

    def controls(t, y):
        s, n, chi, v = y
        oz = road.interp(s, "omega_z")
        return 0.4 * np.sin(0.7 * t), v**2 * (oz + 0.3 * (-0.4 * n - chi)) + 0.8 * np.sin(1.3 * t)

    def rhs(t, y):
        s, n, chi, v = y
        ox, oz = road.interp(s, "omega_x"), road.interp(s, "omega_z")
        ax, ay = controls(t, y)
        dn, dchi, dv, dt = dyn.state_derivatives(n, chi, v, ax, ay, ox, oz)
        return [1 / dt, dn / dt, dchi / dt, dv / dt]

    ode = solve_ivp(rhs, (0.0, 14.0), [5.0, 0.5, 0.0, 9.0], method="DOP853", rtol=1e-11, atol=1e-11,
                    dense_output=True)  # fmt: skip
    t, h = np.linspace(0.5, 13.5, 80), 1e-3
    y = ode.sol(t)
    rate = np.array([rhs(ti, yi) for ti, yi in zip(t, y.T, strict=True)]).T
    accel = (np.array([rhs(ti + h, ode.sol(ti + h)) for ti in t]) - np.array([rhs(ti - h, ode.sol(ti - h))
             for ti in t])).T / (2 * h)  # fmt: skip
    got = dyn.path_forces(road, y[0], rate[0], accel[0], y[1], rate[1], accel[1])
    ax, ay = np.array([controls(ti, yi) for ti, yi in zip(t, y.T, strict=True)]).T
    np.testing.assert_allclose(got["v_mps"], y[3], rtol=1e-8)
    np.testing.assert_allclose(got["chi_rad"], y[2], atol=1e-8)
    # Ω is linear between the road's 1 m nodes and Ω' its nodes' central differences: the
    # metric's rate differs by a few mm/s² from the slope the forward model rides on
    np.testing.assert_allclose(got["ax_mps2"], ax, atol=1e-2)
    np.testing.assert_allclose(got["ay_mps2"], ay, atol=1e-2)
    loads = Loads.at(road, y[0], y[1], y[2], y[3])
    np.testing.assert_allclose(got["fz_mps2"], loads.a_z - loads.g_z, atol=1e-9)


# ---------------------------------------------------------------------- known answers
def test_straight_ahead_on_the_centerline() -> None:
    dn, dchi, dv, dt = dyn.state_derivatives(0.0, 0.0, 10.0, 2.0, 0.0, 0.0, 0.0)
    assert (dn, dchi) == (0.0, 0.0)
    assert dv == pytest.approx(0.2) and dt == pytest.approx(0.1)


def test_steady_turn_on_a_flat_arc() -> None:
    # riding the arc of radius R at speed v needs a_y = v²/R, and then χ stays 0
    v, radius = 12.0, 30.0
    _, dchi, _, _ = dyn.state_derivatives(0.0, 0.0, v, 0.0, v**2 / radius, 0.0, 1 / radius)
    assert dchi == pytest.approx(0.0, abs=1e-15)
    # off the centerline by n, the concentric circle of radius R − n: a_y = v²/(R − n)
    _, dchi, _, _ = dyn.state_derivatives(3.0, 0.0, v, 0.0, v**2 / (radius - 3.0), 0.0, 1 / radius)
    assert dchi == pytest.approx(0.0, abs=1e-15)
    assert dyn.s_dot(v, 0.0, 3.0, 0.0, 1 / radius) == pytest.approx(v * radius / (radius - 3.0))


def test_gravity_and_normal_acceleration() -> None:
    gx, gy, gz = dyn.gravity_road(np.arctan(0.1), 0.0)
    assert gx == pytest.approx(9.81 * 0.1 / np.sqrt(1.01))
    gx, gy, gz = dyn.gravity_driving(0.0, 0.1, np.pi / 2)  # bank pulls right; χ = 90° turns it backwards
    assert (gx, gy) == pytest.approx((-9.81 * np.sin(0.1), 0.0), abs=1e-12)
    # over a crest of pitch rate Ω_y the rider is lifted by v² Ω_y
    assert dyn.normal_acceleration(20.0, 0.0, 0.0, 0.0, 0.01, 0.0) == pytest.approx(-4.0)
    # a rider crossing a road that twists at Ω_x on the centerline: 2 ṡ ṅ Ω_x (a Coriolis term)
    v, chi, ox = 15.0, 0.2, 0.01
    assert dyn.normal_acceleration(v, chi, 0.0, ox, 0.0, 0.0) == pytest.approx(
        2 * v * np.cos(chi) * v * np.sin(chi) * ox
    )


def test_numpy_and_casadi_agree() -> None:
    """Plumbing: the same formulas evaluated by numpy and by CasADi."""
    rng = np.random.default_rng(3)
    sym = ca.SX.sym("x", 12)

    def evaluate(x, xp):
        n, chi, v, ax, ay, oz, pitch, bank, ox, oy, dox, doz = (x[k] for k in range(12))
        return [
            *dyn.state_derivatives(n, chi, v, ax, ay, ox, oz, xp=xp),
            *dyn.point_loads(n, chi, v, pitch, bank, ox, oy, oz, dox, doz, xp=xp),
        ]

    f = ca.Function("f", [sym], [ca.vertcat(*evaluate(sym, ca))])
    for _ in range(50):
        x = rng.uniform([-3, -1, 2, -6, -8, -0.2, -0.3, -0.3, -0.05, -0.05, -0.01, -0.01],
                        [3, 1, 30, 3, 8, 0.2, 0.3, 0.3, 0.05, 0.05, 0.01, 0.01])  # fmt: skip
        np.testing.assert_allclose(np.array(f(x)).ravel(), np.array(evaluate(x, np)), rtol=1e-12, atol=1e-12)
