"""Exploration noise for SB3's off-policy agents (SAC, TD3) beyond SB3's own: Gaussian noise
whose standard deviation decays linearly to 0 over the training."""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.noise import ActionNoise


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
