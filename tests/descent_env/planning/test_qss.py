"""The quasi-steady forward-backward profile against known answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from descent_env.physics.loads import Loads
from descent_env.physics.params import GRAVITY_MPS2, RiderBike
from descent_env.planning.qss import qss_profile
from descent_env.road.synthetic import arc, build_road, l218_like, straight


def test_coasting_down_a_constant_grade(envelopes) -> None:
    rider = RiderBike(max_power_w=0.0)
    env = envelopes["optimal"].with_rider(rider)
    grade, length, v0 = 0.08, 600.0, 5.0
    road = build_road([straight(length)], name="ramp", grade_profile=[(0, grade)], spacing_m=0.5)
    q = qss_profile(road, env, v0_mps=v0)
    k = 0.5 * rider.air_density_kgpm3 * rider.cda_m2 / rider.mass_kg
    g_sin = GRAVITY_MPS2 * np.sin(np.arctan(grade))
    ode = solve_ivp(
        lambda s, y: [(g_sin - k * y[0] ** 2) / y[0], 1 / y[0]], (0, length), [v0, 0.0], rtol=1e-10
    )
    assert q.time_s == pytest.approx(ode.y[1, -1], rel=2e-3)


def test_lateral_limit_on_a_flat_arc(envelopes) -> None:
    env = envelopes["optimal"]
    radius = 50.0
    road = build_road([arc(200.0, radius)], name="arc", spacing_m=0.5)
    q = qss_profile(road, env)
    # independent: the highest speed at which some a_x (here: a scan) makes a_y = v²/R feasible
    ax = np.linspace(-8.0, 2.0, 4001)
    v_lim = brentq(lambda v: float(env.usage(ax, v**2 / radius, Loads(v_mps=v)).min()) - 1, 3, 30)
    np.testing.assert_allclose(q.v_lateral_limit_mps[10:-10], v_lim, rtol=2e-3)


def test_braking_into_the_hairpin_is_feasible(envelopes) -> None:
    env = envelopes["optimal"]
    q = qss_profile(l218_like(), env, v0_mps=10.0)
    hairpin = (q.s_m > 1460) & (q.s_m < 1500)
    assert q.v_mps[hairpin].max() <= q.v_lateral_limit_mps[hairpin].max() + 1e-9
    assert q.ax_mps2.min() < -3.0  # it brakes hard before the hairpin
    assert q.v_mps[q.s_m < 1400].max() > 1.4 * q.v_mps[hairpin].min()


def terminal_speed(rider: RiderBike, grade: float) -> float:
    """The speed at which full power balances drag down a grade: P/(m v) + g sin ϑ = k v²."""
    k = 0.5 * rider.air_density_kgpm3 * rider.cda_m2 / rider.mass_kg
    roots = np.roots([k, 0.0, -GRAVITY_MPS2 * np.sin(np.arctan(grade)), -rider.max_power_w / rider.mass_kg])
    return float(max(r.real for r in roots if abs(r.imag) < 1e-9))


def test_full_power_holds_the_analytic_terminal_speed(envelopes) -> None:
    # friction is far from binding here: only the power limit and drag set the top speed
    rider, grade = RiderBike(), 0.03
    v_star = terminal_speed(rider, grade)
    road = build_road([straight(400.0)], name="ramp", grade_profile=[(0, grade)], spacing_m=1.0)
    q = qss_profile(road, envelopes["optimal"].with_rider(rider), v0_mps=v_star, v_max_mps=60.0)
    np.testing.assert_allclose(q.v_mps[:-20], v_star, rtol=1e-6)  # (free at the end: not braking)
    q = qss_profile(road, envelopes["optimal"].with_rider(rider), v0_mps=v_star - 4.0, v_max_mps=60.0)
    assert v_star - 4.0 < q.v_mps[200] < v_star and np.all(np.diff(q.v_mps) > 0)


def test_a_line_beyond_the_centre_of_curvature_is_refused() -> None:
    """An arc of radius 5 m turning left: a line 4.9 m to its left lies within 0.1 m of the
    centre (1 − n Ω_z = 0.02, the (s, n) frame folding there) and is refused by name; 4.5 m
    (1 − n Ω_z = 0.1) is a line: its path 10 % of the centerline's length, its curvature
    1 / (5 − 4.5) m."""
    from descent_env.planning.qss import line_geometry

    road = build_road([straight(20.0), arc(30.0, 5.0), straight(20.0)], name="bend",
                      grade_profile=((0.0, 0.0),), width_left_m=6.0, width_right_m=6.0)  # fmt: skip
    s = road.s_m
    inside = (s > 25.0) & (s < 45.0)
    with pytest.raises(ValueError, match="beyond the centre of curvature"):
        line_geometry(road, s, np.where(inside, 4.9, 0.0))
    geom = line_geometry(road, s, np.where(inside, 4.5, 0.0))
    mid = np.flatnonzero((s > 30.0) & (s < 40.0))
    np.testing.assert_allclose(geom["path_per_s"][mid], 0.1, rtol=1e-3)
    np.testing.assert_allclose(geom["kappa"][mid], 2.0, rtol=1e-3)
