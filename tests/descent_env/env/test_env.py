"""The Gymnasium env: API checks, determinism, the shared physics, no exploit in ending early."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import descent_env  # noqa: F401  (registers the ids)
from descent_env.controllers.heuristic import CenterlineController, run_episode
from descent_env.physics import dynamics as dyn


def make(**kwargs):
    return gym.make("descent_env/Descent-v0", **kwargs)


def test_gymnasium_and_sb3_checkers_pass_without_warnings(envelopes) -> None:
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(make().unwrapped)
        sb3_check_env(make().unwrapped, warn=True)


def test_seeded_determinism_and_pickling(envelopes) -> None:
    def rollout(seed: int) -> list[float]:
        env = make(random_start=True)
        env.reset(seed=seed)
        env.action_space.seed(seed)
        out = []
        for _ in range(50):
            obs, r, term, trunc, _ = env.step(env.action_space.sample())
            out.append(r)
            if term or trunc:
                break
        return out

    assert rollout(3) == rollout(3)
    assert rollout(3) != rollout(4)
    env = make().unwrapped
    env.reset(seed=0)
    env.step(np.array([0.2, 0.0], dtype=np.float32))
    clone = pickle.loads(pickle.dumps(env))
    a = np.array([0.1, 0.05], dtype=np.float32)
    np.testing.assert_array_equal(clone.step(a)[0], env.step(a)[0])


def test_full_power_holds_the_analytic_terminal_speed(envelopes, tmp_path) -> None:
    # a straight 3 % ramp: at full throttle the envelope's power limit and drag alone set
    # the speed, P/(m v) + g sin ϑ = k v² (friction is far from binding)
    from descent_env.physics.params import RiderBike
    from descent_env.road.files import write_tum_ribbon
    from descent_env.road.synthetic import build_road, straight
    from tests.descent_env.planning.test_qss import terminal_speed

    rider, grade = RiderBike(), 0.03
    v_star = terminal_speed(rider, grade)
    road = build_road([straight(400.0)], name="ramp", grade_profile=[(0, grade)], spacing_m=1.0)
    write_tum_ribbon(road, tmp_path / "ramp.csv")
    for v0 in (v_star, v_star - 4.0):
        env = make(road=str(tmp_path / "ramp.csv"), v0_mps=v0, preview_m=(0.0, 50.0)).unwrapped
        env.reset(seed=0)
        speeds = [env.step(np.array([1.0, 0.0], dtype=np.float32))[4]["v_mps"] for _ in range(150)]
        if v0 == v_star:
            np.testing.assert_allclose(speeds, v_star, rtol=1e-9)
        else:
            assert np.all(np.diff(speeds) > 0) and v_star - 1.0 < speeds[-1] < v_star


def test_rk4_steps_equal_an_adaptive_integration_of_the_same_equations(envelopes) -> None:
    """Plumbing of the integrator: the env's RK4 over Δs against scipy's adaptive solver of
    the same state equations (their physics is held to world coordinates in test_dynamics)."""
    env = make().unwrapped
    env.reset(seed=0)
    road = env.road
    y = np.array([0.0, 0.0, 10.0, 0.0])
    s = 0.0
    rng = np.random.default_rng(1)
    for _ in range(40):
        action = rng.uniform([-0.3, -0.02], [0.3, 0.02]).astype(np.float32)  # stays on the road
        _, _, term, _, info = env.step(action)
        ax, ay = info["applied_ax_mps2"], info["applied_ay_mps2"]

        def rhs(si, yi, ax=ax, ay=ay):
            return dyn.state_derivatives(yi[0], yi[1], yi[2], ax, ay, road.interp(si, "omega_x"),
                                         road.interp(si, "omega_z"))  # fmt: skip

        sol = solve_ivp(rhs, (s, info["s_m"]), y, rtol=1e-11, atol=1e-11)
        y, s = sol.y[:, -1], info["s_m"]
        np.testing.assert_allclose(env._state, y, rtol=1e-6, atol=1e-6)  # RK4 over 2 m vs adaptive
        assert not term


def test_ending_early_never_pays(envelopes) -> None:
    from descent_env.physics.params import RiderBike
    from ocp.min_time import OcpOptions, solve_min_time

    optimum = solve_min_time(
        make().unwrapped.road, RiderBike(), OcpOptions(nodes=600), envelope=envelopes["optimal"]
    )
    rng = np.random.default_rng(0)
    for trial in range(30):
        env = make()
        env.reset(seed=trial)
        total, steps = 0.0, 0
        steer = rng.choice([-1.0, 1.0])
        while True:  # random, then adversarial: full throttle and a hard swerve at a random moment
            a = rng.uniform(-1, 1, 2) if steps < rng.integers(1, 400) else np.array([1.0, steer])
            _, r, term, trunc, info = env.step(a.astype(np.float32))
            total += r
            steps += 1
            if term or trunc:
                break
        assert info["crashed"] or info["stalled"] or info["finished"]
        assert total < -optimum.time_s + 1e-6


def test_braking_to_a_standstill_inside_a_step_is_a_stall(envelopes) -> None:
    """At 2 m/s full braking stops the rider within a 2 m step: no crash, no nonsense state."""
    env = make(road="redebus", v0_mps=2.0).unwrapped
    env.reset(seed=0)
    _, reward, terminated, _, info = env.step(np.array([-1.0, 0.0], dtype=np.float32))
    assert terminated and info["stalled"] and not info["crashed"]
    assert info["s_m"] == 0.0 and info["t_s"] == 0.0 and info["v_mps"] == 2.0
    assert reward == pytest.approx(-env.road.length_m / 2.0)  # the whole road still to go at 2 m/s


def test_nan_action_raises(envelopes) -> None:
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be finite"):
        env.step(np.array([np.nan, 0.0], dtype=np.float32))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"preview_m": (0.0, 5000.0)}, "preview"),
        ({"lateral_margin_m": 3.5}, "wider than the road"),
        ({"ds_m": 0.0}, "ds_m"),
    ],
)
def test_bad_configuration(envelopes, kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        make(**kwargs)
    with pytest.raises(gym.error.Error):
        gym.make("descent_env/Descent-nowhere-v0")


@pytest.mark.parametrize("road", ["l218-like", "redebus", "sa-calobra", "arcalis"])
def test_heuristic_finishes(envelopes, road: str) -> None:
    env = gym.make(f"descent_env/Descent-{road}-v0").unwrapped
    result = run_episode(env, CenterlineController(env), seed=0)
    assert result["finished"] and not result["crashed"]
    assert result["return"] == pytest.approx(-result["time_s"])


def test_replaying_the_optimum_finishes_within_one_percent(envelopes) -> None:
    """The bare optimum rides exactly on the road's edge and the envelope's edge, so any
    feedback correction leaves the road; the optimum planned with small margins
    (0.2 m, 0.2 m/s², 0.2 % slower) leaves the feedback room and is replayed."""
    from descent_env.controllers.replay import ReplayController
    from descent_env.physics.params import RiderBike
    from ocp.min_time import OcpOptions, solve_min_time

    env = make().unwrapped
    env_opt = envelopes["optimal"]
    bare = solve_min_time(env.road, RiderBike(), OcpOptions(nodes=1000), envelope=env_opt)
    planned = solve_min_time(
        env.road,
        RiderBike(),
        OcpOptions(nodes=1000, lateral_margin_m=0.2, gg_margin_mps2=0.2),
        envelope=env_opt,
    )
    result = run_episode(env, ReplayController(env, planned, inset_m=0.0), seed=0)
    assert result["finished"] and not result["crashed"]
    assert result["time_s"] == pytest.approx(bare.time_s, rel=0.01)
    assert result["time_s"] == pytest.approx(planned.time_s, rel=2e-3)
    # the optimum is a true bound: no replay beats it by more than the integration error
    assert result["time_s"] > bare.time_s * (1 - 1e-3)


def test_domain_randomisation_and_preview_noise(envelopes) -> None:
    env = make(mu_range=(0.5, 0.9), mass_range_kg=(60.0, 90.0), preview_noise=0.05)
    riders = [{k: v for k, v in env.reset(seed=k)[1].items() if k.startswith("rider_")} for k in range(5)]
    mus = [r["rider_mu"] for r in riders]
    assert len(set(mus)) == 5 and all(0.5 <= m <= 0.9 for m in mus)
    assert {k: v for k, v in env.reset(seed=2)[1].items() if k.startswith("rider_")} == riders[2]  # seeded
    # lower grip, smaller envelope: the same hard lateral request is clipped harder
    low = make(mu_range=(0.5, 0.5))
    high = make(mu_range=(0.9, 0.9))
    for e in (low, high):
        e.reset(seed=0)
    a = np.array([0.0, 1.0], dtype=np.float32)
    assert low.step(a)[4]["applied_ay_mps2"] < high.step(a)[4]["applied_ay_mps2"]
    with pytest.raises(ValueError, match="mu_range"):
        make(mu_range=(0.1, 0.9))


def test_speed_preview_is_the_maps_centerline_qss_profile(envelopes) -> None:
    from descent_env.planning.qss import qss_profile

    preview = (0.0, 10.0, 40.0, 150.0)
    for kwargs in ({"road": "redebus"}, {"road": "l218-like", "survey_noise_m": 2.0}):
        env = make(speed_preview=True, preview_m=preview, random_start=True, **kwargs).unwrapped
        obs, info = env.reset(seed=4)
        assert obs.shape == (8 + 6 * len(preview),)
        assert np.array_equal(obs[: 8 + 5 * len(preview)], make(preview_m=preview, random_start=True,
                                                                **kwargs).reset(seed=4)[0])  # fmt: skip
        # read from the map (the survey where there is one), at the rider's configured envelope
        profile = qss_profile(env.map_road, env.envelope)
        at = np.minimum(info["s_m"] + np.array(preview), env.road.length_m)
        expected = np.interp(at, profile.s_m, profile.v_mps) / 20
        np.testing.assert_allclose(obs[-len(preview) :], expected, atol=1e-5)
    # redebus's hairpin (radius ~11 m from s ≈ 40 m): the speed ahead drops below the lateral
    # limit on the hairpin, sqrt(μ g r) at most (the envelope's lateral reach is below μ g)
    env = make(road="redebus", speed_preview=True, preview_m=(50.0,)).unwrapped
    v50 = env.reset(seed=0)[0][-1] * 20
    r50 = 1 / abs(env.road.interp(50.0, "omega_z"))
    v_friction = np.sqrt(env.envelope.rider.mu * 9.81 * r50)
    assert 0.6 * v_friction < v50 <= v_friction


def test_heading_scale_only_rescales_the_heading_entry(envelopes) -> None:
    default, fine = make().unwrapped, make(heading_scale_rad=0.1).unwrapped
    a = np.array([0.0, 0.5], dtype=np.float32)  # steer left: a heading error builds up
    for env in (default, fine):
        env.reset(seed=0)
        for _ in range(5):
            obs = env.step(a)[0]
        chi = env._state[1]
    assert chi > 0.01
    o_default, o_fine = default._observation(), fine._observation()
    assert o_default[1] == pytest.approx(chi / (np.pi / 2), rel=1e-6)
    assert o_fine[1] == pytest.approx(chi / 0.1, rel=1e-6)
    assert np.array_equal(np.delete(o_default, 1), np.delete(o_fine, 1)) and np.array_equal(obs, o_fine)
    with pytest.raises(ValueError, match="heading_scale_rad"):
        make(heading_scale_rad=0.0)


@pytest.mark.parametrize("shaping", [False, True])
@pytest.mark.parametrize("noise", [0.0, 0.3])
def test_native_vector_env_equals_sync_vector_env(envelopes, noise, shaping) -> None:
    kwargs = {"random_start": True, "mu_range": (0.6, 0.9), "preview_noise": noise, "qss_shaping": shaping}
    sync = gym.make_vec("descent_env/Descent-v0", num_envs=4, vectorization_mode="sync", **kwargs)
    native = gym.make_vec(
        "descent_env/Descent-v0", num_envs=4, vectorization_mode="vector_entry_point", **kwargs
    )
    o1, _ = sync.reset(seed=5)
    o2, _ = native.reset(seed=5)
    np.testing.assert_allclose(o1, o2, rtol=1e-6, atol=1e-6)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(120):
        a = rng.uniform(-1, 1, (4, 2)).astype(np.float32)  # wild: episodes end and autoreset
        r1 = sync.step(a)
        r2 = native.step(a)
        np.testing.assert_allclose(r1[0], r2[0], rtol=1e-6, atol=1e-5)
        np.testing.assert_allclose(r1[1], r2[1], rtol=1e-9, atol=1e-9)
        np.testing.assert_array_equal(r1[2], r2[2])
        np.testing.assert_array_equal(r1[3], r2[3])
        ends += int(r1[2].sum() + r1[3].sum())
    assert ends >= 4  # the autoreset path was exercised


def test_rgb_array_render(envelopes) -> None:
    from gymnasium.utils.env_checker import check_env

    env = make(render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (480, 640, 3) and first.dtype == np.uint8
    for _ in range(30):
        env.step(np.array([0.3, 0.0], dtype=np.float32))
    later = env.render()
    assert (later != first).any()  # the rider moved, the gauge changed
    env.close()
    check_env(make(render_mode="rgb_array").unwrapped)


def test_native_vector_render_gives_each_riders_scalar_frame_and_pickles(envelopes) -> None:
    # rider i of the vector env is a DescentEnv seeded seed + i: its frame is that env's frame
    from descent_env.env import DescentEnv, DescentVectorEnv

    pool = {"procedural": True, "procedural_pool": 3, "procedural_length_m": 400.0}
    vec = DescentVectorEnv(num_envs=2, render_mode="rgb_array", **pool)
    singles = [DescentEnv(render_mode="rgb_array", **pool) for _ in range(2)]
    vec.reset(seed=5)
    for i, env in enumerate(singles):
        env.reset(seed=5 + i)
    action = np.array([0.2, 0.0], dtype=np.float32)
    for _ in range(12):
        vec.step(np.tile(action, (2, 1)))
        for env in singles:
            env.step(action)
    frames = vec.render()
    assert len(frames) == 2 and vec.metadata["render_fps"] == singles[0].metadata["render_fps"]
    for frame, env in zip(frames, singles, strict=True):
        np.testing.assert_array_equal(frame, env.render())
    assert (frames[0] != frames[1]).any()
    copy = pickle.loads(pickle.dumps(vec))  # the figures stay behind
    assert len(copy.render()) == 2
    with pytest.raises(ValueError, match="render_mode"):
        DescentVectorEnv(num_envs=2, render_mode="human")
    vec.close()


def test_procedural_roads_are_seeded_and_plausible(envelopes) -> None:
    from descent_env.road.synthetic import procedural_road

    env = gym.make("descent_env/Descent-procedural-v0").unwrapped
    env.reset(seed=1)
    a = env.road
    env.reset(seed=2)
    b = env.road
    env.reset(seed=1)
    assert env.road.name == a.name != b.name
    np.testing.assert_array_equal(env.road.omega_z, a.omega_z)
    for seed in range(5):
        road = procedural_road(seed)
        assert 1500 <= road.length_m < 2100
        assert 0.02 <= road.mean_grade <= 0.12
        assert road.min_radius_m >= 8.0 * 0.99
        assert 4.0 <= road.width_m.min() <= road.width_m.max() <= 7.0
    # the wider distribution (the real roads' tightest hairpins, one-lane roads)
    env = gym.make("descent_env/Descent-procedural-v0", procedural_radius_m=(4.0, 150.0),
                   procedural_width_m=(3.0, 7.0), procedural_grade=(-0.07, 0.14)).unwrapped  # fmt: skip
    radii, widths, grades = [], [], []
    for seed in range(12):
        env.reset(seed=seed)
        radii.append(env.road.min_radius_m)
        widths.append(env.road.width_m.min())
        grades.extend(np.tan(env.road.pitch_rad[[0, -1]]))
        assert radii[-1] >= max(4.0, 0.7 * widths[-1]) * 0.99 and 3.0 <= widths[-1] <= 7.0
    assert min(radii) < 8.0 and min(widths) < 4.0 and min(grades) < 0 < max(grades) <= 0.14
    # kinks: 3 m straights between 20 m bends of exactly 10° each
    kinked = procedural_road(3, 600.0, radius_m=(20.0, 20.0), straight_m=(3.0, 3.0), angle_deg=(10.0, 10.0))
    turns = np.trapezoid(np.abs(kinked.dheading_radpm), kinked.s_m) / np.deg2rad(10.0)
    assert kinked.min_radius_m == pytest.approx(20.0, rel=0.01) and turns > 30
    assert turns == pytest.approx(round(turns), abs=0.05)
    with pytest.raises(ValueError, match="straight_m"):
        procedural_road(0, straight_m=(5.0, 1.0))
    from descent_env.env import DescentEnv, DescentVectorEnv

    with pytest.raises(ValueError, match="procedural_pool"):
        DescentVectorEnv(num_envs=2, procedural=True)
    # a pool batches: each rider on the road of the pool a scalar env seeded alike draws
    pool = {"procedural_pool": 4, "procedural_length_m": 500.0}
    vec = gym.make_vec(
        "descent_env/Descent-procedural-v0", 3, vectorization_mode="vector_entry_point", **pool
    )
    vec = vec.unwrapped
    vec.reset(seed=5)
    for i in range(3):
        single = DescentEnv(procedural=True, **pool)
        single.reset(seed=5 + i)
        assert vec._end[i] - vec._start[i] == pytest.approx(single.road.length_m, abs=1.0)


def test_random_starts_are_slow_enough_for_the_bend_they_start_in() -> None:
    from descent_env.env import DescentEnv, DescentVectorEnv, qss_speed

    kw = {"procedural": True, "procedural_pool": 8, "procedural_radius_m": (4.0, 20.0), "random_start": True}
    env = DescentEnv(**kw)
    vec = DescentVectorEnv(16, mu_range=(0.5, 0.75), **kw)
    vec.reset(seed=0)
    slowed = 0
    for k in range(16):
        _, info = env.reset(seed=k)
        v_qss = float(np.interp(info["s_m"], env.road.s_m, qss_speed(env.road, env.envelope)))
        v0 = env._state[2]
        assert v0 == pytest.approx(min(10.0, v_qss), rel=1e-12)
        slowed += v0 < 10.0
        # the vector env's riders alike, a lower μ slower by √(μ / μ_rider)
        road, s = (
            vec._pool_roads[int(np.flatnonzero(vec._starts == vec._start[k])[0])],
            vec._s[k] - vec._start[k],
        )
        v_qss = float(np.interp(s, road.s_m, qss_speed(road, vec.envelope)))
        assert vec._y[k, 2] == pytest.approx(
            min(10.0, v_qss * np.sqrt(vec._mu[k] / vec.envelope.rider.mu)), rel=1e-12
        )
    assert slowed > 0  # tight bends: some starts are slowed


def test_named_roads_join_the_pool_with_their_share_of_its_length() -> None:
    from descent_env.env import DescentEnv, DescentVectorEnv

    kw = {"procedural": True, "procedural_pool": 4, "procedural_length_m": 500.0, "road_pool": ("redebus",)}
    env = DescentEnv(**kw)
    draws = [(env.reset(seed=k), env.road.name)[1] for k in range(2000)]
    length = env._named_pool[0].length_m  # redebus: 220 m
    share = length / (length + 4 * 500.0)
    assert draws.count("redebus") / 2000 == pytest.approx(share, abs=3 * np.sqrt(share * (1 - share) / 2000))
    # the vector env's riders draw alike: a rider on redebus rides redebus's length
    vec = DescentVectorEnv(24, **kw)
    vec.reset(seed=0)
    for i in range(24):
        env.reset(seed=i)
        assert vec._end[i] - vec._start[i] == pytest.approx(env.road.length_m, abs=1.0)
    with pytest.raises(ValueError, match="road_pool"):
        DescentEnv(road_pool=("redebus",))


def test_a_procedural_pool_reuses_its_seeded_roads() -> None:
    from descent_env.env import DescentEnv

    env = DescentEnv(procedural=True, procedural_pool=3)
    lengths = set()
    for k in range(12):
        env.reset(seed=k)
        lengths.add(round(env.road.length_m, 6))
    assert 1 < len(lengths) <= 3  # draws among the pool's three roads


def test_line_preview_is_the_maps_minimum_curvature_line_and_its_speed(envelopes) -> None:
    from descent_env.planning.line import min_curvature_line
    from descent_env.planning.qss import qss_profile

    preview = (0.0, 10.0, 40.0, 150.0)
    p = len(preview)
    both = {"line_preview": True, "speed_preview": True, "preview_m": preview, "random_start": True}
    tasks = ({"road": "redebus", "lateral_margin_m": 0.3}, {"road": "l218-like", "survey_noise_m": 2.0})
    for kwargs in tasks:
        env = make(**both, **kwargs).unwrapped
        obs, info = env.reset(seed=4)
        assert obs.shape == (8 + 8 * p,)
        speed_only = make(speed_preview=True, preview_m=preview, random_start=True, **kwargs).reset(seed=4)[0]
        assert np.array_equal(obs[: 8 + 6 * p], speed_only)
        # the map's line, 0.5 m plus the lateral margin inside its edges, and the speed on it
        road = env.map_road
        n = min_curvature_line(road, 0.5 + env.config.lateral_margin_m)
        at = np.minimum(info["s_m"] + np.array(preview), env.road.length_m)
        wl, wr = road.interp(at, "width_left_m"), road.interp(at, "width_right_m")
        position = (2 * np.interp(at, road.s_m, n) - (wl - wr)) / (wl + wr)
        np.testing.assert_allclose(obs[8 + 6 * p : 8 + 7 * p], position, atol=1e-5)
        assert np.abs(position).max() <= 1 - 2 * (0.5 + env.config.lateral_margin_m) / (wl + wr).max() + 1e-6
        v = qss_profile(road, env.envelope, n_m=n).v_mps
        np.testing.assert_allclose(obs[8 + 7 * p :], np.interp(at, road.s_m, v) / 20, atol=1e-5)
    # riding the line is faster than riding the centerline: on redebus's hairpin (50 m on)
    env = make(road="redebus", line_preview=True, speed_preview=True, preview_m=(50.0,)).unwrapped
    centre_v, _, line_v = env.reset(seed=0)[0][-3:] * np.array([20.0, 1.0, 20.0])
    assert line_v > centre_v


def test_the_residual_env_adds_the_agents_correction_to_the_line_controller(envelopes) -> None:
    from descent_env.controllers.heuristic import LineController

    for road, margin in (("redebus", None), ("l218-like", None), ("redebus", 0.8)):
        plain = make(road=road).unwrapped
        more = {} if margin is None else {"residual_line_margin_mps2": margin}
        residual = make(road=road, residual_line_scale=0.25, **more).unwrapped
        line = LineController(plain, **({} if margin is None else {"margin_mps2": margin}))
        expected = run_episode(plain, line, seed=0)
        # a zero correction rides as the line controller does, step for step (to its float32)
        got = run_episode(residual, lambda obs: np.zeros(2, dtype=np.float32), seed=0)
        assert got == pytest.approx(expected, rel=1e-7)
        assert expected["finished"]
    # a wider margin is a slower base (the last pass: redebus at 0.8 against the default)
    assert (
        margin == 0.8
        and expected["time_s"] > run_episode(plain, LineController(plain), seed=0)["time_s"] * 1.01
    )
    plain, residual = (
        make(road="l218-like").unwrapped,
        make(road="l218-like", residual_line_scale=0.25).unwrapped,
    )
    line = LineController(plain)  # (on l218-like the line's first request lies within the scales)
    residual.reset(seed=0)
    plain.reset(seed=0)
    a = np.array([0.4, -0.2], dtype=np.float32)
    base = line(None)
    info = residual.step(a)[4]
    scales = np.array([residual.config.ax_scale_mps2, residual.config.ay_scale_mps2])
    requested = [info["requested_ax_mps2"], info["requested_ay_mps2"]]
    np.testing.assert_allclose(requested, (base + 0.25 * a) * scales, rtol=1e-6)


def test_a_forward_scale_of_its_own_scales_forward_requests_alone(envelopes) -> None:
    for u in ((0.5, 0.2), (-0.5, -0.2), (1.0, 0.0)):  # the requests: u × the scale of its side
        env = make(road="l218-like", ax_forward_scale_mps2=1.5).unwrapped
        env.reset(seed=0)
        info = env.step(np.array(u, dtype=np.float32))[4]
        want = (u[0] * (1.5 if u[0] > 0 else 8.0), u[1] * 14.0)
        np.testing.assert_allclose([info["requested_ax_mps2"], info["requested_ay_mps2"]], want, rtol=1e-6)
    # what it is for: a forward request beyond the power limit, clipped towards the envelope's
    # interior point, takes the lateral part down with it (at 14 m/s P / (m v) is 0.45 m/s²)
    applied = {}
    for scale in (8.0, 1.0):
        env = make(road="l218-like", v0_mps=14.0, ax_forward_scale_mps2=scale).unwrapped
        env.reset(seed=0)
        applied[scale] = env.step(np.array([0.3, -0.5], dtype=np.float32))[4]["applied_ay_mps2"]
    assert applied[1.0] == pytest.approx(-7.0) and applied[8.0] == pytest.approx(-2.4, abs=0.05)
    # unset, the forward scale is the braking one's, wherever that is set
    from dataclasses import replace

    env = make(road="l218-like", ax_scale_mps2=4.0).unwrapped
    env.reset(seed=0)
    assert env.step(np.array([0.5, 0.0], dtype=np.float32))[4]["requested_ax_mps2"] == pytest.approx(2.0)
    assert replace(env.config, ax_scale_mps2=5.0).forward_scale_mps2 == 5.0
    assert replace(env.config, ax_forward_scale_mps2=1.0, ax_scale_mps2=5.0).forward_scale_mps2 == 1.0
    # the controllers ask for accelerations, so they ride the same under a scale that holds
    # their requests (below them the action's ±1 clips them: the line's reach 1.66 m/s² forward
    # on redebus)
    from descent_env.controllers.heuristic import LineController

    for road in ("redebus", "l218-like"):
        rides = []
        for more in ({}, {"ax_forward_scale_mps2": 3.0}):
            env = make(road=road, **more).unwrapped
            residual = make(road=road, residual_line_scale=0.25, **more).unwrapped
            zero = lambda obs: np.zeros(2, dtype=np.float32)  # noqa: E731
            controllers = ((env, CenterlineController(env)), (env, LineController(env)), (residual, zero))
            rides.append([run_episode(e, c, seed=0) for e, c in controllers])
        for default, scaled in zip(*rides, strict=True):
            assert default["finished"] and scaled == pytest.approx(default, rel=1e-6)
    times = []
    for more in ({}, {"ax_forward_scale_mps2": 1.0}):
        env = make(road="redebus", **more).unwrapped
        times.append(run_episode(env, LineController(env), seed=0)["time_s"])
    assert times[1] > times[0] + 0.1


def test_same_step_autoreset_reports_as_gymnasiums_sync_env() -> None:
    # the native vector env against gymnasium's SyncVectorEnv of the same env (reference)
    from descent_env.env import DescentEnv, DescentVectorEnv

    native = DescentVectorEnv(2, "SameStep", road="redebus")
    sync = gym.vector.SyncVectorEnv(
        [lambda: DescentEnv(road="redebus")] * 2, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP
    )
    native.reset(seed=[0, 1])
    sync.reset(seed=[0, 1])
    a = np.array([[1.0, 1.0], [0.0, 0.0]])  # rider 0 leaves the road within a few steps
    for _ in range(50):
        n_out, s_out = native.step(a), sync.step(a)
        np.testing.assert_allclose(n_out[0], s_out[0], rtol=1e-5, atol=1e-6)
        if "final_info" in s_out[4]:
            break
    n_info, s_info = n_out[4], s_out[4]
    assert set(n_info) == set(s_info)
    for key in ("crashed", "s_m", "t_s", "finished"):  # the reset rider reads as its new episode
        np.testing.assert_allclose(n_info[key], s_info[key], atol=1e-9)
        ended = s_info["_final_info"]  # (entries of riders that did not end are masked out)
        np.testing.assert_allclose(
            n_info["final_info"][key][ended], s_info["final_info"][key][ended], atol=1e-9
        )
    assert n_info["final_info"]["crashed"][0] and not n_info["crashed"][0]
    np.testing.assert_array_equal(n_info["_final_info"], s_info["_final_info"])


@pytest.mark.parametrize("pool", [12, 0], ids=["pool", "fresh"])
def test_procedural_roads_seen_through_surveys_on_their_share(envelopes, pool) -> None:
    """With survey_noise_m on procedural roads, a share of the roads is previewed from a
    GPS survey (each road its own, the same on every visit) while the rider rides the road:
    the rider's entries 0-7 are a clean env's, the preview is the survey's."""
    from descent_env.env import DescentEnv

    kw = {"procedural": True, "procedural_pool": pool, "procedural_length_m": 400.0, "random_start": True}
    noisy = DescentEnv(**kw, survey_noise_m=3.0, survey_share=0.5, survey_seed=7)
    clean = DescentEnv(**kw)
    seen: dict[float, object] = {}
    surveyed = plain = 0
    for episode in range(16):
        o_noisy, _ = noisy.reset(seed=episode)
        o_clean, _ = clean.reset(seed=episode)
        road = noisy.road
        assert np.array_equal(road.s_m, clean.road.s_m) and np.array_equal(
            road.heading_rad, clean.road.heading_rad
        )
        np.testing.assert_array_equal(o_noisy[:8], o_clean[:8])  # the ride: on the true road
        if noisy.map_road is road:
            plain += 1
            np.testing.assert_array_equal(o_noisy, o_clean)
            continue
        surveyed += 1
        assert np.array_equal(noisy.map_road.s_m, road.s_m)  # on the road's grid
        gap = np.abs(np.angle(np.exp(1j * (noisy.map_road.heading_rad - road.heading_rad))))
        assert 0.005 < gap.max() < 0.6  # a 3 m survey: off by some, not lost
        assert not np.allclose(o_noisy[8:], o_clean[8:])
        if pool:  # a pool road's survey is drawn once: the same map when it comes again
            key = float(road.heading_rad.sum())
            assert seen.setdefault(key, noisy.map_road) is noisy.map_road
    assert surveyed >= 3 and plain >= 3  # share 0.5 of 16 episodes
    everyone = DescentEnv(**kw, survey_noise_m=3.0)  # share 1 (default): every road
    for episode in range(4):
        everyone.reset(seed=episode)
        assert everyone.map_road is not everyone.road


def test_a_survey_that_folds_is_drawn_again() -> None:
    """Pool road 90 of the board's train roads: its first 2 m survey curls at the finish
    (a 2.2 m radius on a 3.2 m lane, where no line fits); the map is the next draw."""
    from descent_env.env import episodes
    from descent_env.env.config import EnvConfig
    from descent_env.road.survey import surveyed_road

    ranges = {"radius_m": (4.0, 150.0), "width_m": (3.0, 7.0), "grade": (-0.07, 0.14),
              "straight_m": (3.0, 300.0), "angle_deg": (5.0, 180.0)}  # fmt: skip
    cfg = EnvConfig(procedural=True, procedural_pool=512, survey_noise_m=2.0,
                    **{f"procedural_{k}": v for k, v in ranges.items()})  # fmt: skip
    road = episodes.procedural(90, cfg, pooled=True)
    rng = np.random.default_rng((0, 90))
    rng.uniform()
    assert surveyed_road(road, 2.0, seed=int(rng.integers(2**63))).folds
    survey = episodes.pool_map(road, 90, cfg)
    assert survey is not road and not survey.folds


def test_qss_shaping_adds_each_steps_quasi_steady_time_and_the_rest_at_the_end(envelopes) -> None:
    """Potential-based shaping (Φ = −T_qss to go, 0 once ended): whatever a ride does, its
    shaping terms sum to the quasi-steady time from its start to the finish, integrated
    here from the QSS profile on a fine grid (not the env's τ table); each riding step's is
    that time over its Δs; the ride itself and the other reward parts are unchanged."""
    from descent_env.planning.qss import qss_profile

    def qss_seconds(env, a: float, b: float) -> float:  # ∫ ds / v_qss, v linear between nodes
        profile = qss_profile(env.road, env.envelope)
        s = np.linspace(a, b, max(2, int((b - a) / 0.05)))
        return float(np.trapezoid(1.0 / np.interp(s, profile.s_m, profile.v_mps), s))

    endings = set()
    for seed, policy in enumerate(("line", "swerve", "brake", "line")):
        shaped, plain = make(qss_shaping=True, random_start=True).unwrapped, make(random_start=True).unwrapped
        _, info = shaped.reset(seed=seed)
        plain.reset(seed=seed)
        s0, total, steps = info["s_m"], 0.0, 0
        line = CenterlineController(shaped)
        while True:
            a = {"line": line(shaped._observation()), "swerve": np.array([1.0, 1.0]),
                 "brake": np.array([-1.0, 0.0])}[policy]  # fmt: skip
            s = shaped._s
            obs, r, term, trunc, info = shaped.step(np.asarray(a, dtype=np.float32))
            obs_plain, r_plain, *_ = plain.step(np.asarray(a, dtype=np.float32))
            np.testing.assert_array_equal(obs, obs_plain)
            assert r == pytest.approx(info["reward_time"] + info["reward_penalty"] + info["reward_shaping"])
            assert r - info["reward_shaping"] == pytest.approx(r_plain, abs=1e-12)
            if not term and steps % 50 == 0:
                assert info["reward_shaping"] == pytest.approx(qss_seconds(shaped, s, info["s_m"]), rel=1e-3)
            total += info["reward_shaping"]
            steps += 1
            if term or trunc:
                break
        endings.add(next(k for k in ("finished", "crashed", "stalled") if info[k]))
        assert total == pytest.approx(qss_seconds(shaped, s0, shaped.road.length_m), rel=1e-3)
    assert endings == {"finished", "crashed", "stalled"}


@pytest.mark.parametrize("kwargs", [{}, {"gg_margin_mps2": 0.4, "mu_range": (0.5, 0.9), "road": "redebus"}])
def test_envelope_action_is_the_share_of_the_envelope_it_names(envelopes, kwargs) -> None:
    """``envelope_action``: what the rider gets is the action's share max(|a_x|, |a_y|) of
    the envelope (its gauge, read by the Envelope at the step's start) in the direction
    atan2(a_x, a_y) about the interior point; none clipped, the box's edge on the envelope."""
    from descent_env.physics.loads import Loads

    env = make(envelope_action=True, random_start=True, **kwargs).unwrapped
    rng = np.random.default_rng(3)
    env.reset(seed=0)
    edges = 0
    for step in range(400):
        u = rng.uniform(-1, 1, 2) * (1.0 if step % 3 == 0 else rng.uniform(0.05, 1.0))
        if step % 3 == 0:
            u[rng.integers(2)] = rng.choice([-1.0, 1.0])  # on the box's edge
        u = u.astype(np.float32)
        n, chi, v, _ = env.state
        loads = Loads.at(env.road, env.s_m, n, chi, v)
        envelope, margin = env.envelope, env.config.gg_margin_mps2
        _, _, term, trunc, info = env.step(u)
        ax, ay = info["applied_ax_mps2"], info["applied_ay_mps2"]
        assert not info["clipped"]
        assert float(envelope.usage(ax, ay, loads, margin)) == pytest.approx(np.abs(u).max(), abs=1e-9)
        cx, cy = (float(c) for c in envelope.center_accel(loads))
        assert np.arctan2(ax - cx, ay - cy) == pytest.approx(np.arctan2(*u.astype(float)), abs=1e-9)
        edges += int(np.abs(u).max() == 1.0)
        if term or trunc:
            env.reset(seed=step)
    assert edges > 100
    with pytest.raises(ValueError, match="envelope_action"):
        make(envelope_action=True, residual_line_scale=0.25, line_preview=True)
    # the controllers ask in the action scales' units: refused, not silently wrong
    from descent_env.controllers.heuristic import LineController
    from descent_env.controllers.replay import ReplayController

    for controller in (CenterlineController, LineController, lambda e: ReplayController(e, None)):
        with pytest.raises(ValueError, match="envelope_action"):
            controller(env)


def test_qss_shaping_on_a_pool_reads_each_riders_own_road(envelopes) -> None:
    """A pooled vector env joins its roads on one grid; each rider's shaping is its own
    road's quasi-steady time (integrated here from that road's QSS profile), not the
    joined road's, whose profile carries one road's end speed into the next's start."""
    from descent_env.env import DescentVectorEnv
    from descent_env.planning.qss import qss_profile

    n = 8
    env = DescentVectorEnv(n, road="procedural", procedural=True, procedural_pool=4,
                           procedural_length_m=1000.0, qss_shaping=True)  # fmt: skip
    env.reset(seed=2)
    roads = env._road_of.copy()  # (an ended rider resets on its next step)
    assert len(set(roads.tolist())) >= 3
    total, ended = np.zeros(n), np.zeros(n, dtype=bool)
    rng = np.random.default_rng(0)
    for _ in range(600):
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, (n, 2)).astype(np.float32))
        total += np.where(ended, 0.0, info["reward_shaping"])
        ended |= term
        assert not (trunc & ~ended).any()
        if ended.all():
            break
    assert ended.all()
    for i in range(n):
        road, s0, end = env._pool_roads[roads[i]], env._starts[roads[i]], env._ends[roads[i]]
        profile = qss_profile(road, env.envelope)
        s = np.linspace(0.0, end - s0, 20_000)  # (the joined grid cuts a road to whole metres)
        expected = np.trapezoid(1.0 / np.interp(road.s_m[0] + s, profile.s_m, profile.v_mps), s)
        assert total[i] == pytest.approx(expected, rel=1e-3)
