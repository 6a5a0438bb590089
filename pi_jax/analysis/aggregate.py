"""Aggregate scores across tasks with honest uncertainty: rliable's estimators, in numpy.

Agarwal et al., "Deep RL at the Edge of the Statistical Precipice" (NeurIPS 2021), and their
package rliable: with few seeds per task, compare policies by the interquartile mean (IQM) of
all (seed, task) scores, with confidence intervals from a stratified bootstrap (seeds resampled
within each task), and by the probability that one policy beats another on a task.

Every function takes score matrices of shape [..., R, T]: R runs (seeds) of T tasks, with any
leading batch axes (the bootstrap's replicates). The definitions are rliable's (its
`metrics.aggregate_iqm`, `aggregate_mean`, `aggregate_median`, `probability_of_improvement` and
`library.get_interval_estimates` with the percentile method); they are written here because
rliable 1.2.0's `arch` dependency does not import with pandas 3.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def iqm(scores: np.ndarray) -> np.ndarray:
    """Interquartile mean of all R x T scores: the mean of the middle 50% (as scipy's
    trim_mean(x, 0.25): int(n / 4) scores cut from each end)."""
    scores = np.asarray(scores, dtype=float)
    flat = np.sort(scores.reshape(*scores.shape[:-2], -1), axis=-1)
    n = flat.shape[-1]
    cut = int(0.25 * n)
    return flat[..., cut : n - cut].mean(-1)


def mean(scores: np.ndarray) -> np.ndarray:
    """Mean over tasks of each task's mean score."""
    return np.asarray(scores, dtype=float).mean(-2).mean(-1)


def median(scores: np.ndarray) -> np.ndarray:
    """Median over tasks of each task's mean score."""
    return np.median(np.asarray(scores, dtype=float).mean(-2), axis=-1)


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y): over tasks, the mean of the probability that a run of X scores above a run of
    Y on that task (ties count one half; the Mann-Whitney U statistic over N x K pairs)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    above = x[..., :, None, :] > y[..., None, :, :]
    tied = x[..., :, None, :] == y[..., None, :, :]
    return (above + 0.5 * tied).mean((-3, -2)).mean(-1)


def stratified_resamples(scores: np.ndarray, reps: int, rng: np.random.Generator) -> np.ndarray:
    """[R, T] -> [reps, R, T]: each task's R runs drawn again with replacement, tasks apart."""
    scores = np.asarray(scores, dtype=float)
    runs, tasks = scores.shape
    rows = rng.integers(0, runs, size=(reps, runs, tasks))
    return scores[rows, np.arange(tasks)]


def interval(
    statistic: Callable[..., np.ndarray],
    *scores: np.ndarray,
    reps: int = 20_000,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float, float]:
    """(point estimate, low, high): `statistic` of the score matrices, and its percentile
    confidence interval over `reps` stratified bootstrap replicates (each matrix resampled on
    its own, as rliable does for a pair of policies)."""
    rng = np.random.default_rng(seed)
    point = float(statistic(*scores))
    replicates = statistic(*(stratified_resamples(s, reps, rng) for s in scores))
    tail = 100 * (1 - confidence) / 2
    low, high = np.percentile(replicates, [tail, 100 - tail])
    return point, float(low), float(high)


def iqm_curve(curves: np.ndarray, reps: int = 2_000, confidence: float = 0.95, seed: int = 0):
    """[S, U] seed curves -> (IQM [U], low [U], high [U]): at each point the IQM over seeds and its
    percentile CI over `reps` bootstrap resamples of the seeds (one draw of seeds for the whole
    curve, as rliable's sample-efficiency curves). Points where a seed has no value yet are NaN."""
    curves = np.asarray(curves, dtype=float)
    rng = np.random.default_rng(seed)
    rows = rng.integers(0, curves.shape[0], size=(reps, curves.shape[0]))
    as_scores = lambda c: np.swapaxes(c, -1, -2)[..., None]  # noqa: E731  [..., S, U] -> [..., U, S, 1]
    point = iqm(as_scores(curves))
    tail = 100 * (1 - confidence) / 2
    low, high = np.percentile(iqm(as_scores(curves[rows])), [tail, 100 - tail], axis=0)
    complete = np.isfinite(curves).all(0)
    return tuple(np.where(complete, x, np.nan) for x in (point, low, high))
