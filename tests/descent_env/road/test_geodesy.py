"""Local projection against published WGS84 degree lengths."""

from __future__ import annotations

import numpy as np
import pytest

from descent_env.road.geodesy import latlon_to_local, local_to_latlon


def test_degree_lengths_at_45_degrees() -> None:
    # WGS84 length of one degree at 45°: 111,132.95 m of latitude (about 45°), 78,846.8 m of longitude
    x, y = latlon_to_local(45.5, 0.0, 44.5, 0.0)
    assert y == pytest.approx(111_132.95, rel=2e-5)
    x, y = latlon_to_local(45.0, 1.0, 45.0, 0.0)
    assert x == pytest.approx(78_846.8, rel=2e-5)


def test_origin_and_direction() -> None:
    x, y = latlon_to_local(46.0, 11.0, 46.0, 11.0)
    assert (x, y) == (0.0, 0.0)
    x, y = latlon_to_local(46.001, 11.001, 46.0, 11.0)
    assert x > 0 and y > 0  # east and north


def test_local_to_latlon_inverts_the_projection() -> None:
    x, y = np.array([-20e3, 0.0, 350.0, 15e3]), np.array([12e3, -8e3, 40.0, 0.0])
    lat, lon = local_to_latlon(x, y, 46.14, 11.31)
    back = latlon_to_local(lat, lon, 46.14, 11.31)
    np.testing.assert_allclose(np.column_stack(back), np.column_stack([x, y]), atol=1e-3)
