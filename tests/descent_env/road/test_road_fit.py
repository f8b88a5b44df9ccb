"""The smoothing fit: known geometry recovered through noise, exact when noise-free."""

from __future__ import annotations

import numpy as np
import pytest

from descent_env.road.files import read_tum_ribbon, road_from_file, write_tum_ribbon
from descent_env.road.fit import Smoothing, fit_ribbon
from descent_env.road.synthetic import l218_like


def test_noisy_circle_gives_radius_and_noise_level() -> None:
    rng = np.random.default_rng(0)
    radius, sigma = 60.0, 0.5
    phi = np.linspace(0, 1.5 * np.pi, 700)  # ~0.2 m spacing
    xyz = np.column_stack([radius * np.cos(phi), radius * np.sin(phi), np.zeros_like(phi)])
    xyz[:, :2] += rng.normal(0, sigma, (len(phi), 2))
    road = fit_ribbon(xyz, name="circle", source="test", smoothing=Smoothing(horizontal_m=30.0))
    inner = (road.s_m > 20) & (road.s_m < road.length_m - 20)
    assert np.mean(road.omega_z[inner]) == pytest.approx(1 / radius, rel=0.01)
    # curvature noise of the filter H = 1/(1 + (k/k_c)⁴) on white normal noise of density
    # σ²h: var = σ²h k_c⁵ ∫ x⁴/(1+x⁴)² dx / 2π, the integral being π/(2√2)
    h, k_c = road.length_m / len(phi), 2 * np.pi / 30.0
    expected = np.sqrt(sigma**2 * h * k_c**5 * (np.pi / (2 * np.sqrt(2))) / (2 * np.pi))
    assert 0.6 * expected < np.std(road.omega_z[inner]) < 1.4 * expected
    # the distance to the smoothed line is the normal component of the noise: RMS ≈ σ
    assert road.smoothing.rms_plan_m == pytest.approx(sigma, rel=0.1)
    assert road.length_m == pytest.approx(1.5 * np.pi * radius, rel=2e-3)


def test_smoothing_spline_matches_scipy() -> None:
    from scipy.interpolate import make_smoothing_spline

    from descent_env.road.fit import smoothing_spline

    rng = np.random.default_rng(1)
    u = np.linspace(0, 100, 300) + rng.uniform(-0.1, 0.1, 300)  # uneven, no knots near-tied (next test)
    y = np.sin(u / 7) + rng.normal(0, 0.1, 300)
    w = rng.uniform(0.5, 2, 300)
    uu = np.linspace(0, 100, 999)
    for lam in (0.0, 0.1, 1000.0):
        ref = make_smoothing_spline(u, y, w=w, lam=lam)
        ours = smoothing_spline(u, y, w, lam)
        np.testing.assert_allclose(ours(uu), ref(uu), atol=1e-6)
        np.testing.assert_allclose(ours(uu, 2), ref.derivative(2)(uu), atol=1e-5)


def test_near_tied_knots_are_fitted_as_scipys_spline_of_their_weighted_means() -> None:
    """Points abreast (a ride's repeated runs; fit_ribbon sets ties 0.1 mm apart) under a
    long smoothing length: Reinsch's matrix was not positive definite in floating point.
    The reference is scipy's spline of each tie's weighted mean with its weights summed."""
    from scipy.interpolate import make_smoothing_spline

    from descent_env.road.fit import smoothing_spline

    rng = np.random.default_rng(2)
    base = np.sort(rng.uniform(0, 2000, 400))
    u = np.sort(np.concatenate([base, base[::3] + 1e-4]))  # every third point twice, 0.1 mm on
    y = np.column_stack([np.sin(u / 90), np.cos(u / 60)]) + rng.normal(0, 0.5, (len(u), 2))
    w = rng.uniform(0.5, 2, len(u))
    lam = (150 / (2 * np.pi)) ** 4  # a 150 m wavelength
    ours = smoothing_spline(u, y, w, lam)
    first = np.concatenate([[True], np.diff(u) > 1e-3])
    group = np.cumsum(first) - 1
    ws = np.bincount(group, w)
    for j in range(2):
        ym = np.bincount(group, w * y[:, j]) / ws
        ref = make_smoothing_spline(np.bincount(group, w * u) / ws, ym, w=ws, lam=lam)
        uu = np.linspace(u[0], u[-1], 3001)
        np.testing.assert_allclose(ours(uu)[:, j], ref(uu), atol=1e-6)


def test_closed_loop_is_detected_and_periodic(tmp_path) -> None:
    phi = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    path = tmp_path / "ring.csv"
    table = np.column_stack(
        [100 * np.cos(phi), 100 * np.sin(phi), np.full_like(phi, 5.0), np.full_like(phi, 4.0)]
    )
    np.savetxt(path, table, delimiter=",", header="x_m,y_m,w_tr_right_m,w_tr_left_m", comments="# ")
    road = road_from_file(path)
    assert road.closed
    assert road.length_m == pytest.approx(2 * np.pi * 100, rel=1e-4)
    assert road.heading_rad[-1] - road.heading_rad[0] == pytest.approx(2 * np.pi, abs=1e-3)
    np.testing.assert_allclose(road.omega_z, 0.01, rtol=2e-3)
    np.testing.assert_allclose(road.width_right_m, 5.0, atol=1e-6)
    np.testing.assert_allclose(road.width_left_m, 4.0, atol=1e-6)


def test_synthetic_road_reimported_from_its_sampled_csv(tmp_path) -> None:
    src = l218_like(spacing_m=1.0)
    path = tmp_path / "l218.csv"
    table = np.column_stack([src.x_m, src.y_m, src.z_m, src.width_right_m, src.width_left_m, src.bank_rad])
    np.savetxt(
        path,
        table,
        delimiter=",",
        header="x_m,y_m,z_m,w_tr_right_m,w_tr_left_m,banking_rad",
        comments="",
        fmt="%.6f",
    )
    road = road_from_file(
        path, smoothing=Smoothing(horizontal_m=2.0, vertical_m=2.0, bank_m=2.0, width_m=2.0)
    )
    assert road.length_m == pytest.approx(src.length_m, abs=0.05)
    s = src.s_m
    np.testing.assert_allclose(road.interp(s, "heading_rad"), src.heading_rad, atol=2e-4)
    np.testing.assert_allclose(road.interp(s, "pitch_rad"), src.pitch_rad, atol=1e-4)  # grade kinks
    np.testing.assert_allclose(road.interp(s, "z_m"), src.z_m, atol=2e-3)
    np.testing.assert_allclose(road.interp(s, "bank_rad"), src.bank_rad, atol=5e-3)
    # rates: the synthetic curvature steps at arc ends are C0 in heading rate; away from
    # those kinks the re-fit agrees tightly, and everywhere within a small bound
    err = np.abs(road.interp(s, "omega_z") - src.omega_z)
    assert np.sqrt(np.mean(err**2)) < 5e-4
    assert err.max() < 5e-3
    assert road.smoothing.max_m < 0.01


def test_tum_ribbon_roundtrip_is_exact(tmp_path) -> None:
    src = l218_like()
    path = tmp_path / "ribbon.csv"
    write_tum_ribbon(src, path)
    back = read_tum_ribbon(path)
    for name in (
        "s_m",
        "x_m",
        "z_m",
        "heading_rad",
        "pitch_rad",
        "bank_rad",
        "omega_x",
        "omega_y",
        "omega_z",
        "width_right_m",
    ):
        np.testing.assert_allclose(getattr(back, name), getattr(src, name), rtol=1e-8, atol=1e-9)


def test_densifies_a_two_point_straight() -> None:
    road = fit_ribbon(np.array([[0.0, 0, 10], [100.0, 0, 5]]), name="two", source="test")
    assert road.length_m == pytest.approx(np.hypot(100, 5))
    np.testing.assert_allclose(road.pitch_rad, np.arctan2(5, 100), atol=1e-9)
    np.testing.assert_allclose(road.omega_z, 0, atol=1e-9)


# ---------------------------------------------------------------------- the ends
def _arc_points(radius: float, turn_rad: float, n: int, grade: float = 0.0) -> np.ndarray:
    phi = np.linspace(0, turn_rad, n)
    return np.column_stack([radius * np.sin(phi), radius * (1 - np.cos(phi)), -grade * radius * phi])


@pytest.mark.parametrize("smoothing", [Smoothing(), Smoothing(horizontal_m=0.0, vertical_m=0.0)])
def test_an_exact_arc_keeps_its_radius_to_both_ends(smoothing) -> None:
    # 270° of R = 30 m in 600 points, cut mid-bend at both ends: the radius from end to end
    road = fit_ribbon(_arc_points(30.0, 1.5 * np.pi, 600), name="arc", source="test", smoothing=smoothing)
    np.testing.assert_allclose(1 / road.omega_z, 30.0, rtol=5e-3)
    assert road.length_m == pytest.approx(1.5 * np.pi * 30.0, rel=3e-4)


def test_a_helix_keeps_its_curvature_grade_and_no_bank_to_both_ends() -> None:
    radius, grade = 25.0, 0.08
    road = fit_ribbon(_arc_points(radius, 1.25 * np.pi, 500, grade), name="helix", source="test")
    # a helix: plan curvature 1/R per horizontal metre, so θ' = cos ϑ / R per metre of road
    pitch = np.arctan(grade)
    np.testing.assert_allclose(road.dheading_radpm, np.cos(pitch) / radius, rtol=5e-3)
    np.testing.assert_allclose(road.pitch_rad, pitch, atol=2e-4)
    np.testing.assert_allclose(road.dpitch_radpm, 0.0, atol=2e-4)


def test_a_clothoid_cut_mid_bend_keeps_its_curvature_rate_to_both_ends() -> None:
    from descent_env.road.synthetic import build_road, clothoid

    full = build_road([clothoid(100.0, 0.0, 1 / 30.0)], name="clothoid", spacing_m=0.1)
    cut = (full.s_m >= 25.0) & (full.s_m <= 75.0)  # curvature 1/120 .. 1/40 1/m
    xyz = np.column_stack([full.x_m, full.y_m, full.z_m])[cut]
    road = fit_ribbon(xyz, name="cut clothoid", source="test")
    truth = (25.0 + road.s_m) / 100.0 / 30.0
    np.testing.assert_allclose(road.omega_z, truth, rtol=0, atol=0.012 * truth.max())
