"""The decaying exploration noise: its spread against the linear law written out here, its
copies per rider, zero after the decay, bad arguments refused."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.noise import VectorizedActionNoise

from baselines.noise import DecayingNormalNoise


def test_the_spread_of_each_window_of_draws_follows_the_linear_decay() -> None:
    std, draws = 0.3, 100_000
    np.random.seed(0)  # noqa: NPY002 - the generator the noise draws from, as SB3's
    noise = DecayingNormalNoise(std, draws)
    x = np.array([noise() for _ in range(draws + 1_000)])
    assert x.shape == (draws + 1_000, 2) and x.dtype == np.float32
    k = np.arange(draws)
    for lo in range(0, draws, 10_000):  # each window's variance: the mean of (std (1 - k / draws))²
        window = slice(lo, lo + 10_000)
        expected = np.sqrt(np.mean((std * (1.0 - k[window] / draws)) ** 2))
        assert np.std(x[window]) == pytest.approx(expected, rel=0.03)
    assert np.std(x[:10_000]) > 0.25 and np.std(x[80_000:90_000]) < 0.05
    assert not x[draws:].any()  # none after the decay


def test_each_rider_draws_its_own_copy_and_a_reset_keeps_the_decay() -> None:
    vec = VectorizedActionNoise(DecayingNormalNoise(0.5, 100), n_envs=4)
    for _ in range(60):
        vec()
    vec.reset()  # an episode's end: the decay goes on
    assert [n.sigma for n in vec.noises] == [pytest.approx(0.2)] * 4
    for _ in range(40):
        vec()
    assert not vec().any()


@pytest.mark.parametrize(
    "std, draws, message",
    [(float("nan"), 10, "std must be finite"), (-0.1, 10, "std must be finite and >= 0"),
     (0.1, 0, "draws must be an integer >= 1"), (0.1, 2.5, "draws must be an integer")],
)  # fmt: skip
def test_bad_arguments_are_refused(std, draws, message) -> None:
    with pytest.raises(ValueError, match=message):
        DecayingNormalNoise(std, draws)
