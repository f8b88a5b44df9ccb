"""Aggregate statistics of learned agents over seeds and tasks, as Agarwal et al. (2021,
"Deep RL at the edge of the statistical precipice") recommend: the interquartile mean
(IQM) of the runs × tasks scores, and percentile confidence intervals from a stratified
bootstrap (the runs re-drawn with replacement within each task).

Written here with numpy and scipy: ``rliable`` installs but does not import beside pandas 3
(its ``arch`` dependency, 7.x, fails at import), and its method is these few lines.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.stats import trim_mean


def iqm(scores: np.ndarray) -> float:
    """The mean of the middle 50 % of all runs × tasks scores (25 % trimmed each side)."""
    return float(trim_mean(np.asarray(scores, dtype=float).ravel(), 0.25))


def mean(scores: np.ndarray) -> float:
    return float(np.mean(scores))


def stratified_bootstrap_ci(
    scores: np.ndarray,
    statistic: Callable[[np.ndarray], float],
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float]:
    """The ``confidence`` percentile interval of ``statistic`` over ``reps`` stratified
    bootstrap samples of ``scores`` (runs × tasks: each task's column re-drawn from its own
    runs). One run gives a zero-width interval: there is nothing to re-draw from."""
    x = np.asarray(scores, dtype=float)
    if x.ndim != 2 or x.size == 0:
        raise ValueError(
            f"stratified_bootstrap_ci: scores must be a non-empty runs × tasks array, got {x.shape}"
        )
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"stratified_bootstrap_ci: confidence must be in (0, 1), got {confidence}")
    runs, n_tasks = x.shape
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, runs, size=(reps, runs, n_tasks))
    stats = np.array([statistic(np.take_along_axis(x, p, axis=0)) for p in picks])
    tail = 100.0 * (1.0 - confidence) / 2.0
    lo, hi = np.percentile(stats, [tail, 100.0 - tail])
    return float(lo), float(hi)


def summary(scores: np.ndarray, reps: int = 2000, seed: int = 0) -> dict[str, float]:
    """IQM and mean of ``scores`` (runs × tasks) with their 95 % stratified bootstrap
    intervals, and the number of runs and tasks."""
    x = np.asarray(scores, dtype=float)
    out: dict[str, float] = {"runs": int(x.shape[0]), "tasks": int(x.shape[1])}
    for name, fn in (("iqm", iqm), ("mean", mean)):
        lo, hi = stratified_bootstrap_ci(x, fn, reps=reps, seed=seed)
        out |= {name: fn(x), f"{name}_lo": lo, f"{name}_hi": hi}
    return out
