"""Exploration noise for SB3's off-policy agents beyond SB3's own: Gaussian noise whose
standard deviation decays linearly to 0 over the training (SAC, TD3), and coloured (pink)
noise, correlated along a rider's steps (TD3).

Imports: NumPy, SB3's ``ActionNoise`` and ``colorednoise`` only."""

from __future__ import annotations

import math
import numbers

import numpy as np
from colorednoise import powerlaw_psd_gaussian
from stable_baselines3.common.noise import ActionNoise

#: steps of one coloured-noise sequence (its slowest wave): about one ride of l218-like from
#: the start (925 steps), as the MuJoCo episodes of Eberhard et al. 2023
COLORED_SEQUENCE_STEPS = 1_000


class DecayingNormalNoise(ActionNoise):
    """Gaussian noise on each of ``dim`` actions, its standard deviation decayed linearly from
    ``std`` to 0 over ``draws`` draws and 0 after. SB3 gives each rider of a vector env its
    own copy, drawn once a step (the random warm-up's steps included); the draws come from NumPy's
    global generator, as SB3's ``NormalActionNoise`` does (seeded with the run)."""

    def __init__(self, std: float, draws: int, dim: int = 2) -> None:
        super().__init__()
        if not (np.isfinite(std) and std >= 0.0):
            raise ValueError(f"DecayingNormalNoise: std must be finite and >= 0, got {std!r}")
        if not (isinstance(draws, int) and draws >= 1):
            raise ValueError(f"DecayingNormalNoise: draws must be an integer >= 1, got {draws!r}")
        self.std, self.draws, self.dim, self.drawn = float(std), draws, int(dim), 0

    @property
    def sigma(self) -> float:
        """The standard deviation of the next draw."""
        return self.std * max(0.0, 1.0 - self.drawn / self.draws)

    def __call__(self) -> np.ndarray:
        sigma = self.sigma
        self.drawn += 1
        # NumPy's global generator, which SB3 seeds with the run's seed
        return (np.random.normal(0.0, 1.0, self.dim) * sigma).astype(np.float32)  # noqa: NPY002

    def __repr__(self) -> str:
        return f"DecayingNormalNoise(std={self.std}, draws={self.draws}, drawn={self.drawn})"


class ColoredNoise(ActionNoise):
    """Gaussian noise of standard deviation ``std`` (each sequence's) on each of ``dim``
    actions, its power spectral density along a rider's steps falling as f^−``beta``: 0
    white (SB3's ``NormalActionNoise``), 1 pink, 2 red (a random walk's, near
    Ornstein-Uhlenbeck's). Pink noise explores in runs of a few steps to a whole sequence,
    between white noise's jitter and red noise's drift; it was the best default of the
    off-policy agents' measurements of Eberhard et al., "Pink noise is all you need", ICLR
    2023.

    Drawn a sequence of ``steps`` steps at a time (``colorednoise.powerlaw_psd_gaussian``,
    unit variance), a new one at each episode's start (SB3 resets a rider's noise at its
    episode's end) and when one runs out. Each sequence is seeded from NumPy's global
    generator, which SB3 seeds with the run, so the run repeats, and each rider's copy
    (SB3 gives each rider of a vector env its own) draws sequences of its own."""

    def __init__(self, std: float, beta: float, steps: int = COLORED_SEQUENCE_STEPS, dim: int = 2) -> None:
        super().__init__()

        def real(x: object) -> bool:
            return isinstance(x, numbers.Real) and not isinstance(x, bool) and math.isfinite(x)

        if not (real(std) and std >= 0.0):
            raise ValueError(f"ColoredNoise: std must be finite and >= 0, got {std!r}")
        if not (real(beta) and 0.0 <= beta <= 2.0):
            raise ValueError(f"ColoredNoise: beta must lie in [0, 2], got {beta!r}")
        for name, value, low in (("steps", steps, 2), ("dim", dim, 1)):
            if isinstance(value, bool) or not (isinstance(value, int) and value >= low):
                raise ValueError(f"ColoredNoise: {name} must be an integer >= {low}, got {value!r}")
        self.std, self.beta, self.steps, self.dim = float(std), float(beta), steps, int(dim)
        self.sequence: np.ndarray | None = None
        self.drawn = 0

    def reset(self) -> None:
        self.sequence = None

    def __call__(self) -> np.ndarray:
        if self.sequence is None or self.drawn >= self.steps:
            seed = int(np.random.randint(2**31))  # noqa: NPY002 (the global generator, seeded by SB3)
            self.sequence = powerlaw_psd_gaussian(self.beta, (self.dim, self.steps), random_state=seed)
            self.drawn = 0
        draw = self.sequence[:, self.drawn] * self.std
        self.drawn += 1
        return draw.astype(np.float32)

    def __repr__(self) -> str:
        return f"ColoredNoise(std={self.std}, beta={self.beta}, steps={self.steps})"
