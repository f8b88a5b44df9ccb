"""RiderBike: thesis defaults and clear errors."""

from __future__ import annotations

import math

import pytest

from descent_env.physics.params import PRESETS, RiderBike, preset


def test_thesis_defaults() -> None:
    r = RiderBike()
    assert (r.mass_kg, r.com_height_m, r.wheelbase_m, r.cda_m2, r.air_density_kgpm3, r.mu, r.max_power_w) == (
        80.0, 1.0, 0.99, 0.32, 1.204, 0.75, 500.0,
    )  # fmt: skip
    assert r.front_load_share == pytest.approx(0.45)
    assert r.drag_n(10.0) == pytest.approx(0.5 * 1.204 * 0.32 * 100)
    assert preset("tuck").cda_m2 == 0.20 and preset("wet").mu == 0.5
    assert math.degrees(preset("pedal-strike").roll_limit_rad) == pytest.approx(28.5)
    assert set(PRESETS) >= {"thesis", "tuck", "wet"}


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"mass_kg": -80.0}, "mass_kg"),
        ({"mu": 0.0}, "mu"),
        ({"mu": float("nan")}, "mu"),
        ({"com_to_rear_m": 1.2}, "com_to_rear_m"),
        ({"com_to_rear_m": 0.0}, "com_to_rear_m"),
        ({"braking": "rear_only"}, "braking"),
        ({"roll_limit_rad": 2.0}, "roll_limit_rad"),
        ({"max_power_w": -1.0}, "max_power_w"),
    ],
)
def test_bad_parameters(changes: dict, match: str) -> None:
    with pytest.raises(ValueError, match=f"RiderBike.{match}"):
        RiderBike(**changes)


def test_unknown_preset() -> None:
    with pytest.raises(ValueError, match="unknown rider preset 'fast'"):
        preset("fast")
