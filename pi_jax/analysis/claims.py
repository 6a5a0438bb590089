"""The paper's claim, counted: on how many tasks PI's mean beats each rival's, and PI's mean
relative gain, ours beside the paper's (the lines under the Table-1 report).

`stats` is `tables.seed_stats`: {(env, metric, policy): (mean, std, seeds with a value, seeds)}.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from pi_jax.analysis.runs import METRICS
from pi_jax.config import paper_task


def _mean(stats, env: str, metric: str, policy: str) -> float:
    mean, _, n, _ = stats.get((env, metric, policy), (math.nan, math.nan, 0, 0))
    return mean if n else math.nan


def beats_all(stats, env: str, metric: str, others: Sequence[str]) -> bool:
    """PI's mean above every other policy's that has a value (and there is at least one)."""
    rivals = [_mean(stats, env, metric, p) for p in others]
    rivals = [r for r in rivals if not math.isnan(r)]
    return bool(rivals) and all(_mean(stats, env, metric, "pi") > r for r in rivals)


def mean_gain(pairs: Sequence[tuple[float, float]]) -> float:
    """The mean over tasks of PI's relative gain on a rival, (pi - rival) / |rival|, from
    (pi, rival) pairs; the sign is right for negative rewards too (reacher)."""
    return sum((pi - rival) / abs(rival) for pi, rival in pairs) / len(pairs)


def claim_notes(stats, published, envs: Sequence[str]) -> list[str]:
    """Per metric and rival: the tasks where PI's mean is higher and PI's mean relative gain
    (`mean_gain`), ours against the paper's over the same tasks."""
    notes = []
    for metric, short in METRICS.items():
        parts = []
        for rival in ("scn", "mlp"):
            tasks = [
                e
                for e in dict.fromkeys(envs)
                if not math.isnan(_mean(stats, e, metric, "pi")) and not math.isnan(_mean(stats, e, metric, rival))
            ]
            if not tasks:
                continue
            ours = [(_mean(stats, e, metric, "pi"), _mean(stats, e, metric, rival)) for e in tasks]
            won = sum(pi > other for pi, other in ours)
            part = f"PI > {rival.upper()} on {won} of {len(ours)} tasks, mean gain {mean_gain(ours):+.0%}"
            theirs = [
                (published[(p, metric, "pi")], published[(p, metric, rival)])
                for p in map(paper_task, tasks)
                if (p, metric, rival) in published and (p, metric, "pi") in published
            ]
            if theirs:
                won = sum(pi > other for pi, other in theirs)
                part += f" (the paper: {won} of {len(theirs)}, {mean_gain(theirs):+.0%})"
            parts.append(part)
        if parts:
            notes.append(f"{short} reward: " + "; ".join(parts))
    return notes
