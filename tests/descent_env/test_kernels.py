"""The compiled kernels against the same formulas evaluated by numpy."""

from __future__ import annotations

import numpy as np

from descent_env import dynamics as dyn
from descent_env import kernels
from descent_env.env import EnvConfig, _road_args, advance, road_loads
from descent_env.params import RiderBike
from descent_env.roads import load_road


def test_compiled_state_equations_equal_numpy() -> None:
    rng = np.random.default_rng(0)
    n, chi, v, ax, ay, oz, ox, oy = (rng.uniform(lo, hi, 50) for lo, hi in
                                     ((-3, 3), (-1, 1), (2, 30), (-8, 4), (-9, 9), (-0.1, 0.1), (-0.01, 0.01),
                                      (-0.01, 0.01)))  # fmt: skip
    ref = np.array(dyn.state_derivatives(n, chi, v, ax, ay, oz))
    got = np.array(
        [kernels._derivatives(*a) for a in zip(n, np.cos(chi), np.sin(chi), v, ax, ay, oz, strict=True)]
    ).T
    np.testing.assert_allclose(got, ref, rtol=1e-13)
    ref_az = dyn.normal_acceleration(v, chi, n, ox, oy, oz)
    got_az = [kernels._normal_acceleration(v[k], np.cos(chi[k]), np.sin(chi[k]), n[k], ox[k], oy[k], oz[k])
              for k in range(50)]  # fmt: skip
    np.testing.assert_allclose(got_az, ref_az, rtol=1e-12, atol=1e-15)


def test_compiled_road_loads_equal_the_numpy_road() -> None:
    road = load_road("redebus")  # a real road: pitch, bank and all three curvatures vary
    table, geom = _road_args(road)
    s = np.linspace(0.0, road.length_m, 97)
    n, chi, v = 0.3 * np.sin(s), 0.2 * np.cos(s), 8.0 + s / 50
    ref = road_loads(road, s, n, chi, v)
    got = np.array([kernels._loads(s[k], n[k], chi[k], v[k], table, geom) for k in range(len(s))]).T
    np.testing.assert_allclose(got, np.array([ref.g_x, ref.g_y, ref.g_z, ref.a_z]), rtol=1e-12, atol=1e-12)


def test_step_applies_the_envelopes_clip(envelopes) -> None:
    # the step's applied acceleration is Envelope.clip of its request under the same loads
    road = load_road("l218-like")
    env = envelopes["optimal"].with_rider(RiderBike())
    cfg = EnvConfig()
    rng = np.random.default_rng(1)
    s = rng.uniform(0, road.length_m - 5, 64)
    y = np.column_stack(
        [rng.uniform(-2, 2, 64), rng.uniform(-0.3, 0.3, 64), rng.uniform(3, 25, 64), np.zeros(64)]
    )
    a = rng.uniform(-1, 1, (64, 2))
    out = advance(road, env, cfg, s, y, a, None)
    loads = road_loads(road, s, y[:, 0], y[:, 1], y[:, 2])
    ax, ay, clipped = env.clip(a[:, 0] * cfg.ax_scale_mps2, a[:, 1] * cfg.ay_scale_mps2, loads)
    np.testing.assert_allclose(out["applied_mps2"], np.column_stack([ax, ay]), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(out["clipped"], clipped)
    assert clipped.any() and not clipped.all()
