"""Analytic roads from the synthetic builder: known curvature, pitch, bank and geometry."""

from __future__ import annotations

import numpy as np
import pytest

from descent_env.road.synthetic import arc, bend, build_road, clothoid, l218_like, straight


def _circle_radius(x: np.ndarray, y: np.ndarray) -> float:
    """Least-squares circle through plan-view points (Kasa fit), an independent check."""
    a = np.column_stack([2 * x, 2 * y, np.ones_like(x)])
    cx, cy, c = np.linalg.lstsq(a, x**2 + y**2, rcond=None)[0]
    return float(np.sqrt(c + cx**2 + cy**2))


@pytest.mark.parametrize("radius", [25.0, -40.0])
def test_flat_arc_has_omega_z_one_over_radius(radius: float) -> None:
    road = build_road([arc(100.0, radius)], name="arc", spacing_m=0.5)
    np.testing.assert_allclose(road.omega_z, 1 / radius, rtol=1e-12)
    np.testing.assert_allclose(road.omega_x, 0, atol=1e-15)
    np.testing.assert_allclose(road.omega_y, 0, atol=1e-15)
    assert _circle_radius(road.x_m, road.y_m) == pytest.approx(abs(radius), rel=1e-7)
    assert road.min_radius_m == pytest.approx(abs(radius))
    # heading turned by length / radius
    assert road.heading_rad[-1] - road.heading_rad[0] == pytest.approx(100.0 / radius)


def test_helix_constant_pitch_and_curvature() -> None:
    grade, k = 0.08, 1 / 30.0  # heading rate per metre of road
    road = build_road([arc(400.0, 30.0)], name="helix", grade_profile=[(0, grade)], spacing_m=0.5)
    pitch = np.arctan(grade)
    np.testing.assert_allclose(road.pitch_rad, pitch)
    np.testing.assert_allclose(road.grade, grade)
    # geodesic curvature of an unbanked helix = its curvature cos²ϑ / R_h, R_h = cos ϑ / θ'
    r_h = np.cos(pitch) / k
    assert _circle_radius(road.x_m, road.y_m) == pytest.approx(r_h, rel=1e-7)
    np.testing.assert_allclose(road.omega_z, np.cos(pitch) ** 2 / r_h, rtol=1e-12)
    np.testing.assert_allclose(road.omega_x, -k * np.sin(pitch), rtol=1e-12)  # twist
    np.testing.assert_allclose(road.omega_y, 0, atol=1e-15)
    # constant pitch: the drop is length · sin ϑ
    assert road.drop_m == pytest.approx(400.0 * np.sin(pitch), rel=1e-9)


def test_banked_straight() -> None:
    road = build_road([straight(200.0)], name="banked", bank_profile_rad=[(0, 0.1)])
    np.testing.assert_allclose(road.bank_rad, 0.1)
    np.testing.assert_allclose(road.omega_z, 0, atol=1e-15)
    np.testing.assert_allclose(road.omega_x, 0, atol=1e-15)
    # left edge up: the left edge is higher by w sin γ
    left = road.world(100.0, 2.0)
    right = road.world(100.0, -2.0)
    assert left[2] - right[2] == pytest.approx(4.0 * np.sin(0.1))


def test_angles_integrate_back_to_the_centerline() -> None:
    road = l218_like(spacing_m=0.25)
    # tangent from the angles against the centred finite difference of positions
    # (truncation error κ²h²/6 ≈ 2.6e-5 in the 20 m hairpin)
    xyz = np.column_stack([road.x_m, road.y_m, road.z_m])
    fd = (xyz[2:] - xyz[:-2]) / (2 * road.spacing_m)
    np.testing.assert_allclose(road.tangent(road.s_m[1:-1]), fd, atol=5e-5)
    # heading rate against the derivative of the heading
    np.testing.assert_allclose(
        np.gradient(road.heading_rad, road.s_m)[1:-1], road.dheading_radpm[1:-1], atol=2e-3
    )


def test_clothoid_curvature_ramps_linearly() -> None:
    road = build_road([clothoid(60.0, 0.0, 0.05)], name="clothoid", spacing_m=0.5)
    np.testing.assert_allclose(road.omega_z, 0.05 * road.s_m / 60.0, atol=1e-12)
    assert road.heading_rad[-1] == pytest.approx(0.5 * 0.05 * 60.0)


def test_l218_like_statistics() -> None:
    road = l218_like()
    assert road.length_m == pytest.approx(1850.0)
    assert road.mean_grade == pytest.approx(0.05, abs=0.002)
    assert len(road.segments) == 8
    assert road.min_radius_m == pytest.approx(20.0, rel=0.01)
    hairpin = road.s_m[road.omega_z < -0.9 / 20.0]
    assert hairpin.min() < 1480.0 < hairpin.max()  # right-hand, around s ≈ 1,480 m
    np.testing.assert_allclose(road.width_m, 6.6)
    assert road.heading_rad[-1] - road.heading_rad[0] == pytest.approx(np.deg2rad(55 - 80 + 45 - 170))


def test_bend_turns_its_angle() -> None:
    road = build_road(bend(-20.0, 170.0, 15.0), name="hairpin")
    assert road.heading_rad[-1] == pytest.approx(-np.deg2rad(170.0))


def test_bad_segments() -> None:
    with pytest.raises(ValueError, match="length_m"):
        straight(0.0)
    with pytest.raises(ValueError, match="radius_m"):
        arc(10.0, 0.0)


@pytest.mark.parametrize(("radius", "left", "right", "folds"), [
    (4.0, 3.5, 1.0, False),  # 1 − 3.5/4 = 0.125: the inner (left) edge short of the centre
    (4.0, 3.9, 1.0, True),  # 0.025
    (-4.0, 3.9, 1.0, False),  # turning right: the wide left side is the outer one
    (-4.0, 1.0, 3.9, True),
])  # fmt: skip
def test_a_ribbon_folds_where_its_inner_edge_reaches_the_centre(radius, left, right, folds) -> None:
    road = build_road([straight(20.0), arc(10.0, radius), straight(20.0)], name="bend",
                      width_left_m=left, width_right_m=right)  # fmt: skip
    assert road.folds is folds
