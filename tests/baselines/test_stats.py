"""The aggregate statistics against cases worked by hand and against normal theory."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.stats import iqm, stratified_bootstrap_ci, summary


def test_iqm_is_the_mean_of_the_middle_half() -> None:
    # 8 scores: the middle 4 of the sorted values are 2, 3, 4, 5 (by hand)
    scores = np.array([[9.0, 0.0], [3.0, 4.0], [5.0, 2.0], [1.0, 100.0]])
    assert iqm(scores) == pytest.approx((2 + 3 + 4 + 5) / 4)


def test_the_bootstrap_interval_of_a_mean_matches_normal_theory() -> None:
    # 400 runs of one task, σ = 1: the 95 % interval of the mean is ±1.96 σ / √n
    rng = np.random.default_rng(3)
    x = rng.normal(0.5, 1.0, size=(400, 1))
    lo, hi = stratified_bootstrap_ci(x, lambda s: float(np.mean(s)), reps=2000)
    half = 1.96 * x.std(ddof=1) / np.sqrt(len(x))
    assert (hi - lo) / 2 == pytest.approx(half, rel=0.1)
    assert (lo + hi) / 2 == pytest.approx(x.mean(), abs=0.2 * half)


def test_the_bootstrap_redraws_runs_within_each_task() -> None:
    # every run scores the same on a task: re-drawing runs within tasks changes nothing
    # (re-drawing cells across tasks would); tasks differ, so the IQM's interval has width 0
    x = np.tile([0.2, 0.9, 0.5], (6, 1))
    s = summary(x, reps=500)
    assert s["iqm_lo"] == s["iqm_hi"] == pytest.approx(s["iqm"])
    assert s["mean_lo"] == s["mean_hi"] == pytest.approx(x.mean())
    assert (s["runs"], s["tasks"]) == (6, 3)
    # runs that trade one task for the other: every run's mean is 0.5, so re-drawing whole
    # runs gives an interval of width 0; re-drawing each task's runs on their own does not
    y = np.array([[0.0, 1.0], [1.0, 0.0]] * 10)
    lo, hi = stratified_bootstrap_ci(y, lambda s: float(np.mean(s)), reps=500)
    assert lo < 0.45 and hi > 0.55


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="runs × tasks"):
        stratified_bootstrap_ci(np.zeros(3), np.mean)
    with pytest.raises(ValueError, match="confidence"):
        stratified_bootstrap_ci(np.zeros((2, 2)), np.mean, confidence=1.5)
