"""How large each run's updates were: over a window of updates, the mean of its KL and clipping
metrics and, where the run logged them, of each branch's update and change of output
(pi_jax.learners.onpolicy.diagnostics). `updates.md` of `python -m pi_jax.report`, and `kl.md`,
its KL and clipping alone, a column per policy.

The window leaves out the first updates (a fresh policy barely moves) and the last (the
annealed learning rate shrinks every step): it compares the policies where they learn.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from pi_jax.analysis.markdown import table_lines
from pi_jax.analysis.runs import RunCurves, policy_order
from pi_jax.analysis.tables import mean_and_std
from pi_jax.config import ConfigError
from pi_jax.run.directory import read_metrics

WINDOW = (200, 600)
"""Updates first..last (inclusive) averaged by default: issue 28's window, of the paper preset's 977."""
COLUMNS = (
    "approx_kl",
    "final_kl",
    "exact_kl",
    "clip_fraction",
    "kl_past_target",
    "steps_taken",
    "update_norm_linear",
    "update_norm_nonlinear",
    "update_norm_lstm",
    "action_change_linear",
    "action_change_nonlinear",
    "action_change_lstm",
)


def window_means(rows: Sequence[dict], window: tuple[int, int] = WINDOW) -> dict[str, float]:
    """{column: mean over the rows (every seed) of updates in `window`}; NaN for a column the
    rows lack or leave empty there."""
    first, last = window
    inside = [row for row in rows if first <= row["update"] <= last]
    means = {}
    for column in COLUMNS:
        values = [row.get(column, math.nan) for row in inside]
        finite = [v for v in values if not math.isnan(v)]
        means[column] = float(np.mean(finite)) if finite else math.nan
    return means


def run_window_means(runs: Sequence[RunCurves], window: tuple[int, int] = WINDOW) -> dict[tuple[str, str], dict]:
    """{(env, policy label): `window_means`} of each run that reaches the window."""
    means = {}
    for run in runs:
        rows = read_metrics(run.run_dir)
        if rows and max(row["update"] for row in rows) >= window[0]:
            means[(run.env, run.policy)] = window_means(rows, window)
    return means


def updates_table(runs: Sequence[RunCurves], means: dict, window: tuple[int, int] = WINDOW) -> str | None:
    """A markdown table, a row per run in `means` (`run_window_means(runs, window)`: those that
    reach the window): the window's means of COLUMNS (those that no run has left out) and the
    run's final reward; None if no run reaches it."""
    if not means:
        return None
    shown = [c for c in COLUMNS if any(not math.isnan(m[c]) for m in means.values())]
    finals = {(run.env, run.policy): final_reward_text(run) for run in runs}
    rows = [
        [env, policy, *("–" if math.isnan(m[c]) else f"{m[c]:.3g}" for c in shown), finals[(env, policy)]]
        for (env, policy), m in means.items()
    ]
    first, last = window
    return (
        "\n".join(table_lines(["task", "policy", *shown, "final reward"], rows))
        + f"\n\nMeans over updates {first}-{last} and every seed (metrics.csv; pi_jax/analysis/update_sizes.py). "
        "`approx_kl` is PPO's mean over its minibatch steps, each measured before the step; `final_kl` the KL "
        "on the whole rollout after the update, both read at the sampled actions; `exact_kl` the closed-form KL "
        "of the two Gaussians at the rollout's observations, which reads none; `kl_past_target` the share of "
        "steps taken past a KL of 0.02 (docs/stability.md); `final reward` where the run ended (summary.json, "
        "mean ± std over seeds). A dash: the run did not log it, or its policy has no such branch.\n"
    )


def kl_table(means: dict, window: tuple[int, int] = WINDOW) -> str | None:
    """A markdown table, a row per task and a column per policy (in `policy_order`) of `means`
    (`run_window_means`): the window's mean approx_kl / clip_fraction, the measure of how far
    each update moved the policy; None if no run reaches the window."""
    if not means:
        return None
    envs = list(dict.fromkeys(env for env, _ in means))
    policies = sorted(dict.fromkeys(policy for _, policy in means), key=policy_order)

    def cell(m: dict | None) -> str:
        return "–" if m is None else f"{m['approx_kl']:.3f} / {m['clip_fraction']:.2f}"

    rows = [[env, *(cell(means.get((env, policy))) for policy in policies)] for env in envs]
    first, last = window
    return (
        "\n".join(table_lines(["task", *policies], rows))
        + f"\n\napprox_kl / clip_fraction, each the mean over updates {first}-{last} and every seed "
        "(metrics.csv; pi_jax/analysis/update_sizes.py): how far each update moved the policy, read at the "
        "actions it learned from (on Ant-v5 two to three times the move itself for MLP and SCN, "
        "docs/stability.md). A dash: no such run, or one too short.\n"
    )


def final_reward_text(run: RunCurves) -> str:
    """The run's final reward, mean ± std over its seeds ("–" before it has one)."""
    mean, std, count = mean_and_std(list(run.final_reward.values()))
    return f"{mean:.1f} ± {std:.1f}" if count else "–"


def parse_window(text: str) -> tuple[int, int]:
    """ "FIRST-LAST" (e.g. "75-100") as (first, last); ConfigError unless 1 <= first <= last."""
    first, dash, last = text.partition("-")
    if not (dash and first.isdigit() and last.isdigit() and 1 <= int(first) <= int(last)):
        raise ConfigError(f"--updates expects FIRST-LAST with 1 <= FIRST <= LAST, e.g. 200-600; got {text!r}")
    return int(first), int(last)
