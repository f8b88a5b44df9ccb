"""The steady-motion NLP and the database against analytic cases (DESIGN §3-4).

Each case has a closed-form answer from the force and moment balance of a rigid body; the
NLP (reference) and the database must both give it within 0.5 %."""

from __future__ import annotations

import math

import pytest

from descent_env.envelope.model import solve_boundary
from descent_env.physics.loads import Loads
from descent_env.physics.params import RiderBike

G = 9.81
RIDER = RiderBike()
M = RIDER.mass_kg
STOPPIE = RIDER.com_to_front_m / RIDER.com_height_m  # (w − b) / h


def both(env, loads: Loads, alpha: float) -> tuple[float, float]:
    nlp = solve_boundary(RIDER, loads, alpha)
    assert nlp.success, nlp.status
    return nlp.r_mps2, float(env.radius_from_origin(alpha, loads))


def test_pure_lateral_at_low_speed_is_mu_g(envelopes) -> None:
    loads = Loads(v_mps=3.0)
    for alpha in (0.0, math.pi):
        nlp, db = both(envelopes["optimal"], loads, alpha)
        # at 3 m/s the rear thrust against drag (2.2 N) costs < 0.1 % of the lateral grip
        assert nlp == pytest.approx(RIDER.mu * G, rel=0.005)
        assert db == pytest.approx(RIDER.mu * G, rel=0.005)
        assert nlp < RIDER.mu * G  # but it does cost something


def test_braking_limited_by_the_stoppie() -> None:
    for v in (5.0, 15.0):
        drag = RIDER.drag_n(v) / M
        expected = G * STOPPIE + drag
        assert G * STOPPIE < RIDER.mu * G  # the stoppie binds before the tyres
        nlp = solve_boundary(RIDER, Loads(v_mps=v), -math.pi / 2)
        assert nlp.r_mps2 == pytest.approx(expected, rel=0.005)
        assert nlp.forces_n["nr"] == pytest.approx(0.0, abs=1e-3)  # rear wheel unloaded


def test_forward_acceleration_power_limited(envelopes) -> None:
    for v, pitch in ((8.0, 0.0), (12.0, math.atan(0.08))):
        loads = Loads.on_road(v, pitch)
        expected = RIDER.max_power_w / (M * v) - RIDER.drag_n(v) / M + G * math.sin(pitch)
        nlp, db = both(envelopes["optimal"], loads, math.pi / 2)
        assert nlp == pytest.approx(expected, rel=0.005)
        assert db == pytest.approx(expected, rel=0.005)


def test_banking_shifts_the_diagram_sideways(envelopes) -> None:
    # low speed: τ_y ∈ [−μ, μ] with N = m g cos γ and gravity g sin γ to the right
    bank = math.radians(8)
    loads = Loads.on_road(3.0, 0.0, bank)
    left, left_db = both(envelopes["optimal"], loads, 0.0)
    right, right_db = both(envelopes["optimal"], loads, math.pi)
    assert left == pytest.approx(G * (RIDER.mu * math.cos(bank) - math.sin(bank)), rel=0.005)
    assert right == pytest.approx(G * (RIDER.mu * math.cos(bank) + math.sin(bank)), rel=0.005)
    assert (left_db, right_db) == pytest.approx((left, right), rel=0.005)


def test_pitch_shifts_the_diagram_along_ax(envelopes) -> None:
    pitch, v = math.radians(6), 10.0
    loads = Loads.on_road(v, pitch)
    expected = G * math.cos(pitch) * STOPPIE - G * math.sin(pitch) + RIDER.drag_n(v) / M
    nlp, db = both(envelopes["optimal"], loads, -math.pi / 2)
    assert nlp == pytest.approx(expected, rel=0.005)
    assert db == pytest.approx(expected, rel=0.005)


def test_normal_load_scales_the_tyre_limited_part(envelopes) -> None:
    base = solve_boundary(RIDER, Loads(v_mps=3.0), 0.0).r_mps2
    for a_z in (3.0, -2.0):  # a valley, a crest
        nlp, db = both(envelopes["optimal"], Loads(v_mps=3.0, a_z=a_z), 0.0)
        assert nlp == pytest.approx(base * (G + a_z) / G, rel=0.005)
        assert db == pytest.approx(nlp, rel=1e-4)


def test_roll_limit_while_pedalling() -> None:
    roll = math.radians(28.5)
    rider = RiderBike(roll_limit_rad=roll)
    loads = Loads(v_mps=5.0)
    # pure lateral needs a little thrust against drag, so it is capped at tan(28.5°) g
    capped = solve_boundary(rider, loads, 0.0)
    assert capped.r_mps2 == pytest.approx(G * math.tan(roll), rel=0.005)
    # coasting and braking: any lean; the lateral limit with light braking is not capped
    braking = solve_boundary(rider, loads, -0.3)
    free = solve_boundary(RIDER, loads, -0.3)
    assert braking.r_mps2 == pytest.approx(free.r_mps2, rel=1e-6)
    assert abs(braking.roll_rad) > roll


def test_miss_is_reported_not_returned() -> None:
    # 30 m/s on the flat with no power: zero acceleration is infeasible (drag) and the
    # ray of pure forward acceleration never meets the envelope
    rider = RiderBike(max_power_w=0.0)
    point = solve_boundary(rider, Loads(v_mps=30.0), math.pi / 2)
    assert not point.success and math.isnan(point.r_mps2)
    assert "Infeasible" in point.status


def test_bad_input() -> None:
    with pytest.raises(ValueError, match="v_mps must be finite"):
        solve_boundary(RIDER, Loads(v_mps=float("nan")), 0.0)
    with pytest.raises(ValueError, match="v_mps must be > 0"):
        solve_boundary(RIDER, Loads(v_mps=0.0), 0.0)
    with pytest.raises(ValueError, match="alpha_rad"):
        solve_boundary(RIDER, Loads(v_mps=5.0), float("inf"))
