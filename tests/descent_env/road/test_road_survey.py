"""Noisy road data: a GPS survey of a road, and the env riding the road with it as its map."""

from __future__ import annotations

import numpy as np
import pytest

from descent_env.env import DescentEnv
from descent_env.road.bundled import load_road
from descent_env.road.survey import correlated_noise, surveyed_road
from descent_env.road.synthetic import arc, build_road, straight


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a**2)))


def test_correlated_noise_has_the_std_and_correlation_asked_for() -> None:
    e = correlated_noise(20_000, 1.5, 4.0, np.random.default_rng(0))
    assert np.std(e) == pytest.approx(1.5, rel=1e-9)
    lag = lambda k: np.corrcoef(e[:-k], e[k:])[0, 1]  # noqa: E731
    # a Gaussian filter of std c gives the correlation exp(−k² / 4c²)
    assert lag(4) == pytest.approx(np.exp(-16 / 64), abs=0.05)
    assert lag(24) < 0.05


def test_survey_error_grows_with_the_gps_error() -> None:
    road = load_road("l218-like")
    assert surveyed_road(road, 0.0) is road
    curvature = _rms(road.omega_z)
    errors = {}
    for sigma in (0.02, 0.5, 2.0):
        survey = surveyed_road(road, sigma, seed=1)
        np.testing.assert_array_equal(survey.s_m, road.s_m)
        np.testing.assert_array_equal(survey.width_left_m, road.width_left_m)
        np.testing.assert_array_equal(survey.bank_rad, road.bank_rad)
        errors[sigma] = _rms(survey.omega_z - road.omega_z) / curvature
    # a near-perfect survey gives the road back (the GPX smoothing and resampling: a few %)
    assert errors[0.02] < 0.05
    # curvature errors grow about linearly with the position error (the fit is linear)
    assert 0.05 < errors[0.5] < 0.3 and 2.5 < errors[2.0] / errors[0.5] < 6
    same, other = surveyed_road(road, 1.0, seed=3), surveyed_road(road, 1.0, seed=4)
    np.testing.assert_array_equal(same.omega_z, surveyed_road(road, 1.0, seed=3).omega_z)
    assert np.abs(same.omega_z - other.omega_z).max() > 1e-3
    with pytest.raises(ValueError, match="sigma_m"):
        surveyed_road(road, -1.0)


def test_survey_of_a_road_passing_over_itself_keeps_its_loop() -> None:
    # a 270° left loop of radius 20 m whose exit passes 3 m under its entry (Sa Calobra's
    # knot): 150 m east, the loop, 150 m south, crossing the entry straight at s = 130 m
    # (above) and s = 264 m (2.7 m below); the map must turn the loop where the road does
    road = build_road(
        [straight(150.0), arc(1.5 * np.pi * 20.0, 20.0), straight(150.0)], name="knot",
        grade_profile=((0.0, 0.02),), width_left_m=2.0, width_right_m=2.0,
    )  # fmt: skip
    k = np.searchsorted(road.s_m, [130.0, 264.2])
    assert np.hypot(*(road.world(road.s_m[k], 0.0)[0, :2] - road.world(road.s_m[k], 0.0)[1, :2])) < 1.5
    turned = lambda r, a, b: float(np.sum(r.omega_z[(r.s_m >= a) & (r.s_m < b)]) * r.spacing_m)  # noqa: E731
    assert turned(road, 100.0, 330.0) == pytest.approx(1.5 * np.pi, abs=0.06)
    for seed in range(6):
        survey = surveyed_road(road, 2.0, seed=seed)
        # a GPS error of 2 m turns the map's heading by up to 0.26 rad (measured), never by
        # the 90° between the branches that cross, and the map turns the whole loop
        error = np.angle(np.exp(1j * (survey.heading_rad - road.heading_rad)))
        assert np.abs(error).max() < 0.6, seed
        assert turned(survey, 100.0, 330.0) == pytest.approx(1.5 * np.pi, abs=0.35), seed
        # and the map is a ribbon of its own: its curvature integrates to its heading's change
        heading = np.unwrap(survey.heading_rad)
        for a, b in ((100.0, 330.0), (0.0, 150.0), (150.0, 250.0)):
            ia, ib = np.searchsorted(road.s_m, [a, b])
            change = heading[ib] - heading[ia]
            assert np.trapezoid(survey.omega_z[ia : ib + 1], road.s_m[ia : ib + 1]) == pytest.approx(
                change, abs=0.02
            )


@pytest.mark.parametrize("name", ["redebus", "sa-calobra", "mount-panorama", "arcalis"])
def test_the_benchmarks_gps_maps_head_where_their_roads_do(name) -> None:
    # the bundled real roads surveyed as the -gps2 tasks survey them (σ 2 m, seed 1; arcalis
    # has no such task): within 0.35 rad of the road's heading everywhere
    # (measured 0.24-0.27); before 0.6.0 Sa Calobra's knot and a 5 m hairpin were read off
    # the survey's other branch (errors of 3.1 and 1.4 rad), arcalis's hairpins 0.68 rad
    road = load_road(name)
    survey = surveyed_road(road, 2.0, seed=1)
    assert np.abs(np.angle(np.exp(1j * (survey.heading_rad - road.heading_rad)))).max() < 0.35


def test_env_rides_the_true_road_and_previews_the_survey() -> None:
    true, noisy = DescentEnv(), DescentEnv(survey_noise_m=2.0, survey_seed=1)
    a, b = true.reset(seed=0)[0], noisy.reset(seed=0)[0]
    rng = np.random.default_rng(0)
    for _ in range(60):
        act = np.array([rng.uniform(-0.2, 0.3), rng.uniform(-0.05, 0.05)], dtype=np.float32)
        a, ra, *_ = true.step(act)
        b, rb, *_ = noisy.step(act)
        assert ra == rb  # the same road under the wheels
        np.testing.assert_array_equal(a[:8], b[:8])  # the rider's own state and envelope
    assert np.abs(a[8:] - b[8:]).max() > 0.01  # the look-ahead comes from the survey
