"""The SB3 vector env equals the scalar env rider for rider, resets included."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.vec_env import DescentSB3VecEnv, make_vec_env
from descent_env.env import DescentEnv


def test_sb3_vec_env_matches_the_scalar_env_through_a_crash_and_reset() -> None:
    vec = DescentSB3VecEnv(3, seed=7, road="redebus", mu_range=(0.6, 0.9))
    singles = [DescentEnv(road="redebus", mu_range=(0.6, 0.9)) for _ in range(3)]
    obs = vec.reset()
    for i, env in enumerate(singles):
        o, _ = env.reset(seed=7 + i)
        np.testing.assert_allclose(obs[i], o, atol=1e-6)
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(400):
        a = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        vec.step_async(a)
        obs, reward, done, infos = vec.step_wait()
        for i, env in enumerate(singles):
            o, r, term, trunc, _ = env.step(a[i])
            assert reward[i] == np.float32(r)
            assert done[i] == (term or trunc)
            if done[i]:
                ended += 1
                np.testing.assert_allclose(infos[i]["terminal_observation"], o, atol=1e-6)
                assert infos[i]["episode"]["r"] < 0
                # the vector env resets at once; the scalar one from its own generator: the
                # next episode's first observation (its rider's μ among the reach entries)
                np.testing.assert_allclose(obs[i], env.reset()[0], atol=1e-6)
            else:
                np.testing.assert_allclose(obs[i], o, atol=1e-6)
    assert ended > 0  # random actions crash: the reset path was exercised


def test_make_vec_env_falls_back_to_monitored_envs_for_procedural_roads() -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv

    assert isinstance(make_vec_env(2, seed=0, road="redebus"), DescentSB3VecEnv)
    vec = make_vec_env(2, seed=0, procedural=True, procedural_length_m=400.0)
    assert isinstance(vec, DummyVecEnv)
    assert vec.reset().shape == (2, vec.observation_space.shape[0])


@pytest.mark.parametrize("survey", [{}, {"survey_noise_m": 2.0}], ids=["map", "surveys"])
def test_pooled_procedural_riders_match_the_scalar_env_on_their_roads(survey) -> None:
    """Riders batched on a pool of procedural roads: each rider draws the road a scalar env
    with the same pool and seed draws, and rides it the same (the pool's joined road is
    resampled on a 1 m grid: agreement to the interpolation, not bit for bit); with
    surveys, each pool road's preview and line plan read from the same survey (whose
    curvature changes faster: where the preview is held at the finish the joined grid,
    up to 1 m short, reads it that much early)."""
    atol = 2e-2 if survey else 2e-3
    kw = {
        **survey,
        "procedural": True,
        "procedural_pool": 5,
        "procedural_length_m": 600.0,
        "speed_preview": True,
        "line_preview": True,
        "residual_line_scale": 0.25,
        "residual_line_margin_mps2": 0.6,
    }
    vec = make_vec_env(2, seed=3, **kw)
    assert isinstance(vec, DescentSB3VecEnv)
    core = vec.core
    singles = [DescentEnv(**kw) for _ in range(2)]
    obs = vec.reset()
    for i, env in enumerate(singles):
        o, _ = env.reset(seed=3 + i)
        assert core._end[i] - core._start[i] == pytest.approx(env.road.length_m, abs=1.0)
        np.testing.assert_allclose(obs[i][:8], o[:8], atol=2e-3)  # the rider's own
        np.testing.assert_allclose(obs[i], o, atol=atol)
    # a constant correction to the line controller's action: its ride to the end, a finish or a crash
    a = np.tile(np.array([[0.1, 0.0]], dtype=np.float32), (2, 1))
    ended = [False, False]
    for _ in range(400):
        vec.step_async(a)
        obs, reward, done, _ = vec.step_wait()
        for i, env in enumerate(singles):
            if ended[i]:
                continue
            o, r, term, trunc, info = env.step(a[i])
            # the pooled road ends up to 1 m short: its rider may finish a step early
            early = done[i] and not (term or trunc)
            assert done[i] == (term or trunc) or env.road.length_m - info["s_m"] <= env.config.ds_m + 1.0
            # a crash costs the distance to go at 2 m/s (the shorter road: up to 0.5 s less)
            assert reward[i] == pytest.approx(r, rel=1e-3, abs=0.5 if done[i] else 0.0) or early
            ended[i] = bool(done[i])
            if not done[i]:
                np.testing.assert_allclose(obs[i][:8], o[:8], atol=2e-3)  # the rider's own
                np.testing.assert_allclose(obs[i], o, atol=atol)
    assert all(ended)
