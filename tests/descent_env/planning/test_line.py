"""The minimum-curvature line: analytic cases, an independent solver, and its speed."""

from __future__ import annotations

import numpy as np
import pytest

from descent_env.planning.line import min_curvature_line
from descent_env.planning.qss import line_geometry, qss_profile
from descent_env.road.synthetic import arc, build_road, straight

HALF_WIDTH_M, INSET_M = 3.0, 0.5


def _corner(radius_m: float, angle_deg: float = 90.0):
    turn = radius_m * np.deg2rad(angle_deg)
    return build_road([straight(150.0), arc(turn, radius_m), straight(150.0)], name="corner",
                      width_left_m=HALF_WIDTH_M, width_right_m=HALF_WIDTH_M)  # fmt: skip


def test_a_straight_road_is_ridden_on_its_centre() -> None:
    road = build_road([straight(300.0)], name="straight", width_left_m=2.0, width_right_m=1.0)
    np.testing.assert_allclose(min_curvature_line(road, INSET_M), 0.0, atol=1e-3)


@pytest.mark.parametrize("radius_m", [15.0, 30.0, 60.0])
def test_a_corner_is_taken_outside_apex_outside(radius_m: float) -> None:
    road = _corner(radius_m)
    n = min_curvature_line(road, INSET_M)
    h = HALF_WIDTH_M - INSET_M
    assert n.min() >= -h - 1e-6 and n.max() <= h + 1e-6
    apex = int(np.argmin(abs(road.s_m - (150.0 + radius_m * np.pi / 4))))
    assert n[apex] == pytest.approx(h, abs=1e-3)  # the inside edge (a left corner)
    assert n[road.s_m < 150.0].min() == pytest.approx(-h, abs=1e-3)  # from the outside edge
    geo = line_geometry(road, road.s_m, n)
    # less squared curvature than the centerline, but, by geometry, a peak no lower than
    # the widest arc that fits (tangent to the outside edge before and after, touching the
    # apex: ρ = R + h (1 + cos 45°) / (1 − cos 45°))
    bending = np.trapezoid(geo["kappa"] ** 2 * geo["path_per_s"], road.s_m)
    assert bending < 0.8 * np.trapezoid(road.omega_z**2, road.s_m)
    c = np.cos(np.pi / 4)
    assert geo["kappa"].max() >= 1 / (radius_m + h * (1 + c) / (1 - c))


def test_the_line_is_the_programmes_optimum_by_an_independent_solver() -> None:
    """The same bounded least squares, min ‖D n + Ω_z‖², by scipy's exact active-set
    solver (BVLS, dense: a short corner; without the line's end conditions n' = 0, which
    cost nothing after straights)."""
    import scipy.sparse as sp
    from scipy.optimize import lsq_linear

    road = build_road([straight(60.0), arc(40.0, 20.0), straight(60.0)], name="short",
                      width_left_m=HALF_WIDTH_M, width_right_m=HALF_WIDTH_M)  # fmt: skip
    k, ds = road.n_points, road.spacing_m
    d2 = sp.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(k - 2, k)) / ds**2
    h = HALF_WIDTH_M - INSET_M
    ref = lsq_linear(d2.toarray(), -road.omega_z[1:-1], bounds=(-h, h), method="bvls").x
    n = min_curvature_line(road, INSET_M)

    def objective(x: np.ndarray) -> float:
        return float(np.sum((d2 @ x + road.omega_z[1:-1]) ** 2))

    assert objective(n) == pytest.approx(objective(ref), rel=2e-3)  # (the line's small centre weight)
    corner = (road.s_m > 60.0) & (road.s_m < 100.0)  # (on straights any straight line bends alike)
    np.testing.assert_allclose(n[corner], ref[corner], atol=0.05)
    assert objective(n) < 0.7 * objective(np.zeros(k))  # the centerline bends more


def test_its_quasi_steady_speed_beats_the_centerlines(envelopes) -> None:
    road = _corner(20.0)
    envelope = envelopes["optimal"]
    n = min_curvature_line(road, INSET_M)
    line, centre = qss_profile(road, envelope, n_m=n), qss_profile(road, envelope)
    apex = road.s_m > 150.0
    assert line.v_mps[apex].min() > 1.05 * centre.v_mps[apex].min() and line.time_s < centre.time_s
    with pytest.raises(ValueError, match="inset_m"):
        min_curvature_line(road, -0.1)
