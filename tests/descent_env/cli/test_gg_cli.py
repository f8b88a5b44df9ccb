"""``descent gg``: JSON boundary and limits, plot, clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from descent_env.cli import main
from descent_env.physics.params import RiderBike


def test_gg_json(envelopes, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["gg", "--speed-mps", "10", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["alpha_rad"]) == len(out["ax_mps2"]) == len(out["ay_mps2"]) >= 72
    rider = RiderBike()
    drag = rider.drag_n(10.0) / rider.mass_kg
    assert out["max_brake_mps2"] == pytest.approx(
        9.81 * rider.com_to_front_m / rider.com_height_m + drag, rel=1e-4
    )
    assert out["max_accel_mps2"] == pytest.approx(500 / (80 * 10) - drag, rel=1e-6)
    assert out["max_lateral_left_mps2"] == pytest.approx(out["max_lateral_right_mps2"], rel=1e-6)
    r = np.hypot(out["ax_mps2"], out["ay_mps2"])
    assert r.max() <= max(out["max_lateral_left_mps2"], out["max_brake_mps2"]) * 1.2


def test_gg_options_and_plot(envelopes, tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "gg.png"
    args = ["gg", "--speed-mps", "12", "--bank-deg", "5", "--margin-mps2", "1.2", "--braking", "front_only"]
    assert main([*args, "--json", "-o", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["rider"]["braking"] == "front_only"
    assert (
        out["max_lateral_right_mps2"] > out["max_lateral_left_mps2"]
    )  # bank 5° left up: gravity helps right turns
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_gg_bad_input(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["gg", "--speed-mps", "nan"]) == 2
    assert "--speed-mps: expected a finite number in (0, 60], got 'nan'" in capsys.readouterr().err
    assert main(["gg", "--mu", "-1"]) == 2
    assert "--mu: expected a finite number in [0.2, 1.4], got '-1'" in capsys.readouterr().err


def test_sensitivity_trends() -> None:
    """The chapter-4 trends, on single-μ tables: a higher or further-forward CoM brakes
    less (stoppie), a heavier rider or more drag accelerates less, more grip turns more."""
    from dataclasses import replace

    from descent_env.envelope.query import Envelope
    from descent_env.physics.loads import Loads

    base = RiderBike()
    loads = Loads(v_mps=10.0)

    def limits(rider: RiderBike) -> dict[str, float]:
        return Envelope.for_rider(rider, mu_grid=(rider.mu, rider.mu + 0.05)).limits(loads)

    low, high = limits(replace(base, com_height_m=0.9)), limits(replace(base, com_height_m=1.05))
    assert low["max_brake_mps2"] > high["max_brake_mps2"]
    back, front = (
        limits(replace(base, com_to_rear_m=0.40 * 0.99)),
        limits(replace(base, com_to_rear_m=0.55 * 0.99)),
    )
    assert back["max_brake_mps2"] > front["max_brake_mps2"]
    env = Envelope.for_rider(base)
    light, heavy = (
        env.with_rider(replace(base, mass_kg=60)).limits(loads),
        env.with_rider(replace(base, mass_kg=90)).limits(loads),
    )
    assert light["max_accel_mps2"] > heavy["max_accel_mps2"]
    dry, wet = env.limits(loads, mu=0.9), env.limits(loads, mu=0.5)
    assert dry["max_lateral_left_mps2"] > wet["max_lateral_left_mps2"]
    assert dry["max_lateral_left_mps2"] == pytest.approx(0.9 / 0.5 * wet["max_lateral_left_mps2"], rel=0.02)
