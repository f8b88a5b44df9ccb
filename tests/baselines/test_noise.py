"""The decaying exploration noise: its spread against the linear law written out here, its
copies per rider, zero after the decay, bad arguments refused. The coloured noise: its
spectrum's slope against the power law, measured by a periodogram written here; its
spread, its copies per rider, its episodes and its seed."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.noise import VectorizedActionNoise

from baselines.noise import COLORED_SEQUENCE_STEPS, ColoredNoise, DecayingNormalNoise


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


def _spectral_slope(x: np.ndarray) -> float:
    """The slope of log power against log frequency of sequences ``x`` (rows), their
    periodograms averaged, fitted over frequencies 4 … n/4 (NumPy's FFT, not colorednoise's)."""
    n = x.shape[1]
    power = np.mean(np.abs(np.fft.rfft(x - x.mean(axis=1, keepdims=True), axis=1)) ** 2, axis=0)
    f = np.fft.rfftfreq(n)
    band = slice(4, n // 4)
    return float(np.polyfit(np.log(f[band]), np.log(power[band]), 1)[0])


@pytest.mark.parametrize("beta", [0.0, 1.0, 2.0])
def test_the_noise_spectrum_falls_as_f_to_the_minus_beta_with_the_spread_asked(beta) -> None:
    np.random.seed(0)  # noqa: NPY002 - the generator the noise draws its sequences' seeds from
    noise = ColoredNoise(0.3, beta)
    rides = []
    for _ in range(200):  # episodes of one sequence each
        noise.reset()
        rides.append([noise() for _ in range(COLORED_SEQUENCE_STEPS)])
    x = np.array(rides)  # (episode, step, action)
    assert x.shape == (200, COLORED_SEQUENCE_STEPS, 2) and x.dtype == np.float32
    for action in range(2):
        assert _spectral_slope(x[:, :, action]) == pytest.approx(-beta, abs=0.1)
    # each sequence's spread (colorednoise's normalisation; over the episodes' sequences
    # together red noise spreads wider, its slowest waves differing from one to the next)
    assert np.mean(np.std(x, axis=1)) == pytest.approx(0.3, rel=0.08)
    lag1 = np.mean([np.corrcoef(r[:-1, 0], r[1:, 0])[0, 1] for r in x])
    assert (lag1 < 0.05) if beta == 0.0 else (lag1 > 0.5)  # white jitters; pink and red run on


def test_each_rider_draws_its_own_sequences_an_episode_starts_a_new_one_and_the_seed_repeats() -> None:
    def draws(reset_at: int) -> np.ndarray:
        np.random.seed(3)  # noqa: NPY002
        vec = VectorizedActionNoise(ColoredNoise(0.2, 1.0, steps=50), n_envs=3)
        out = []
        for k in range(120):  # past two sequences of 50
            if k == reset_at:
                vec.reset([1])  # rider 1's episode ends
            out.append(vec())
        return np.array(out)  # (step, rider, action)

    a, b = draws(reset_at=30), draws(reset_at=30)
    assert np.array_equal(a, b)  # seeded by NumPy's global generator: the run repeats
    assert np.corrcoef(a[:, 0, 0], a[:, 2, 0])[0, 1] < 0.6  # riders' sequences their own
    assert not np.allclose(a[:50, 0], a[50:100, 0])  # a new sequence when one runs out
    c = draws(reset_at=1_000)  # no reset
    assert np.array_equal(a[:30], c[:30]) and np.array_equal(a[:50, 0], c[:50, 0])
    assert not np.allclose(a[30:50, 1], c[30:50, 1])  # the reset rider drew a new sequence


@pytest.mark.parametrize(
    "std, beta, steps, message",
    [(float("nan"), 1.0, 10, "std must be finite"), (-0.1, 1.0, 10, "std must be finite and >= 0"),
     (0.1, float("nan"), 10, "beta must lie in"), (0.1, 2.5, 10, "beta must lie in"),
     (0.1, 1.0, 1, "steps must be an integer >= 2"), (0.1, 1.0, 2.5, "steps must be an integer"),
     (float("inf"), 1.0, 10, "std must be finite"), ("0.1", 1.0, 10, "std must be finite"),
     (0.1, None, 10, "beta must lie in"), (0.1, True, 10, "beta must lie in"),
     (0.1, 1.0, True, "steps must be an integer")],
)  # fmt: skip
def test_bad_coloured_noise_arguments_are_refused(std, beta, steps, message) -> None:
    with pytest.raises(ValueError, match=message):
        ColoredNoise(std, beta, steps)
