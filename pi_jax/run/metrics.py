"""Host-side metrics of a run: per-seed learning curves and the paper's Table-1 metrics.

The compiled program returns a few scalars per update and seed; these turn them
into the `average_reward` and `final_reward` of `summary.json`.
"""

from __future__ import annotations

import math
import pathlib
from collections.abc import Sequence
from typing import Any

import jax
import numpy as np

from pi_jax.learners.onpolicy.trainer import RECENT_EPISODES, TrainState
from pi_jax.run.directory import read_metrics


def final_rewards(state: TrainState) -> np.ndarray:
    """[S] mean return of each seed's last RECENT_EPISODES finished episodes (NaN if none)."""
    recent = np.asarray(state.recent_returns)
    finished = np.asarray(state.episodes_finished)
    out = np.full(recent.shape[0], math.nan)
    for s, n in enumerate(finished):
        if n > 0:
            out[s] = recent[s, : min(int(n), RECENT_EPISODES)].mean()
    return out


class LearningCurves:
    """Per-seed running sums of the learning curve, for `average_reward`, plus the latest point."""

    def __init__(self, num_seeds: int):
        self.sums = np.zeros(num_seeds)
        self.points = np.zeros(num_seeds)
        self.latest = np.full(num_seeds, math.nan)

    def add(self, episode_return: np.ndarray, has_episodes: np.ndarray) -> None:
        """Adds K updates of [S, K] means (only where an episode finished)."""
        self.sums += np.where(has_episodes, np.asarray(episode_return, np.float64), 0.0).sum(1)
        self.points += has_episodes.sum(1)
        for s, row in enumerate(has_episodes):
            finished = np.flatnonzero(row)
            if finished.size:
                self.latest[s] = episode_return[s, finished[-1]]

    @classmethod
    def from_metrics_file(cls, run_dir: pathlib.Path, seeds: Sequence[int], last_update: int) -> LearningCurves:
        """Rebuilds the sums of `seeds` (the run's seed numbers, in order) from the rows of
        metrics.csv up to `last_update` (when resuming from that update's checkpoint; later rows
        are dropped and trained again)."""
        curves = cls(len(seeds))
        index = {seed: i for i, seed in enumerate(seeds)}
        for row in read_metrics(run_dir):
            if row["episodes"] > 0 and row["update"] <= last_update:
                s = index[int(row["seed"])]
                value = float(np.float32(row["episode_return"]))  # the float32 the program returned
                curves.sums[s] += value
                curves.points[s] += 1
                curves.latest[s] = value
        return curves

    def average(self) -> np.ndarray:
        return np.where(self.points > 0, self.sums / np.maximum(self.points, 1), math.nan)


def all_finite(tree) -> bool:
    return all(bool(np.isfinite(np.asarray(x)).all()) for x in jax.tree.leaves(tree))


def table_metrics(seeds: Sequence[int], average: np.ndarray, final: np.ndarray) -> dict[str, Any]:
    """The paper's Table-1 metrics of `seeds` (seed numbers; average and final are [S] in their
    order), per seed and their mean over seeds."""
    return {
        "per_seed": {
            str(seed): {"average_reward": float(average[s]), "final_reward": float(final[s])}
            for s, seed in enumerate(seeds)
        },
        "mean": {"average_reward": _nanmean(average), "final_reward": _nanmean(final)},
    }


def over_seeds(per_seed: dict[str, dict[str, float]], dtype=np.float64) -> dict[str, Any]:
    """An eval.json entry: `per_seed` ({seed: {"mean", "std"}} of each seed's episode returns) with
    the mean and std over the seeds' means, computed in `dtype` (the evaluation's own: float32 for
    MJX's returns, float64 for Gymnasium's), so a merged run recomputes them bit for bit."""
    means = np.array([entry["mean"] for entry in per_seed.values()], dtype)
    return {"per_seed": per_seed, "mean": float(means.mean()), "std": float(means.std())}


def _nanmean(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if finite.size else math.nan
