"""The Road container: interpolation, world coordinates, reversal, validation."""

from __future__ import annotations

import numpy as np
import pytest

from descent_env.errors import RoadDataError
from descent_env.road.synthetic import arc, build_road, l218_like, straight


def test_interp_is_linear_and_clamps() -> None:
    road = build_road([straight(10.0)], name="s", grade_profile=[(0, 0.0), (10, 0.1)])
    s = np.array([-5.0, 2.5, 7.25, 99.0])
    np.testing.assert_allclose(
        road.interp(s, "grade"), np.tan(np.arctan([0.0, 0.025, 0.0725, 0.1])), rtol=1e-3
    )
    assert road.interp(2.5, "s_m") == pytest.approx(2.5)


def test_world_offsets_are_lateral_and_metric() -> None:
    road = l218_like()
    s = np.linspace(0, road.length_m, 50)
    p0, p1 = road.world(s), road.world(s, 2.0)
    np.testing.assert_allclose(np.linalg.norm(p1 - p0, axis=1), 2.0)
    np.testing.assert_allclose(np.sum((p1 - p0) * road.tangent(s), axis=1), 0, atol=1e-12)
    # left is left: the cross product t × l points up (the road normal)
    m = np.cross(road.tangent(s), road.lateral(s))
    assert (m[:, 2] > 0.99).all()


def test_reversed_twice_is_identity_and_flips_the_physics() -> None:
    road = l218_like()
    rev = road.reversed()
    assert rev.drop_m == pytest.approx(-road.drop_m)
    s = np.linspace(1, road.length_m - 1, 97)
    # the same point seen from the other direction: curvature and bank change sign
    np.testing.assert_allclose(
        rev.interp(road.length_m - s, "omega_z"), -road.interp(s, "omega_z"), atol=1e-9
    )
    np.testing.assert_allclose(
        rev.interp(road.length_m - s, "bank_rad"), -road.interp(s, "bank_rad"), atol=1e-12
    )
    np.testing.assert_allclose(rev.world(road.length_m - s, 1.0), road.world(s, -1.0), atol=1e-9)
    back = rev.reversed()
    for name in ("x_m", "heading_rad", "omega_z", "width_left_m"):
        np.testing.assert_allclose(
            getattr(back, name), getattr(road, name) + (2 * np.pi if name == "heading_rad" else 0), atol=1e-9
        )


def test_closed_road_wraps() -> None:
    road = build_road([arc(2 * np.pi * 50, 50.0)], name="ring")
    ring = type(road)(**{**road.__dict__, "closed": True})
    L = ring.length_m
    np.testing.assert_allclose(ring.world(L + 10.0), ring.world(10.0), atol=1e-6)
    assert ring.interp(L + 10.0, "heading_rad") == pytest.approx(ring.interp(10.0, "heading_rad") + 2 * np.pi)


def test_arrays_are_read_only() -> None:
    road = l218_like()
    with pytest.raises(ValueError):
        road.x_m[0] = 1.0
    with pytest.raises(ValueError):
        road.omega_z[0] = 1.0


def test_validation_names_the_field() -> None:
    road = build_road([straight(10.0)], name="s")
    fields = {k: v for k, v in road.__dict__.items() if not k.startswith("omega") and k != "grade"}
    bad = fields | {"width_left_m": np.full(road.n_points, -1.0)}
    with pytest.raises(RoadDataError, match="width_left_m: negative width"):
        type(road)(**bad)
    bad = fields | {"z_m": np.where(road.s_m > 5, np.nan, 0.0)}
    with pytest.raises(RoadDataError, match="z_m: non-finite"):
        type(road)(**bad)
    bad = fields | {"s_m": road.s_m**1.1}
    with pytest.raises(RoadDataError, match="uniform"):
        type(road)(**bad)


def test_mirrored_flips_curvature_and_bank_not_pitch() -> None:
    road = l218_like()
    m = road.mirrored()
    np.testing.assert_allclose(m.omega_z, -road.omega_z, atol=1e-15)
    np.testing.assert_allclose(m.bank_rad, -road.bank_rad)
    np.testing.assert_allclose(m.omega_y, road.omega_y, atol=1e-15)
    np.testing.assert_allclose(m.world(m.s_m, 1.0)[:, 1], -road.world(road.s_m, -1.0)[:, 1], atol=1e-9)


def test_concatenated_roads_keep_each_road_on_its_stretch() -> None:
    from descent_env.road.ribbon import concatenate
    from descent_env.road.synthetic import procedural_road

    roads = [procedural_road(k, 400.0) for k in range(3)]
    joined, starts, ends = concatenate(roads, "three")
    assert starts[0] == 0.0 and (starts[1:] == ends[:-1] + 1.0).all()
    for road, a, b in zip(roads, starts, ends, strict=True):
        assert road.length_m - 1.0 < b - a <= road.length_m
        s = np.linspace(0.0, b - a, 77)
        for name in ("omega_z", "pitch_rad", "bank_rad", "width_left_m"):
            # resampled at 1 m: a linear interpolant of one, off by up to 1 % of a step's change
            np.testing.assert_allclose(joined.interp(a + s, name), road.interp(s, name), atol=5e-4)
