"""Each learner beside PPO: per task and policy, the average and final reward of the policy's
runs under another learner ("pi/acktr", "pi/acktr[acktr_cont]") as a share of the same policy's
PPO run on the same task ("pi"). `learners.md` of `python -m pi_jax.report`.

The paper says ACKTR gives results similar to PPO's; `SIMILAR` is how close counts as that.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from pi_jax.analysis.markdown import table_lines
from pi_jax.analysis.runs import METRICS, RunCurves, label_parts, policy_order
from pi_jax.analysis.tables import seed_stats

SIMILAR = 0.9
"""A learner's final reward at least this share of PPO's counts as similar to PPO's."""


def _ppo_label(label: str) -> str:
    """ "pi/acktr[acktr_cont]" -> "pi": the run it is measured against."""
    return label_parts(label)[0]


def share_of_ppo(value: float, ppo: float) -> float:
    """value / ppo; NaN where PPO's mean is not positive (a share of a negative return, as on
    reacher, reads backwards)."""
    return value / ppo if ppo > 0 and not math.isnan(value) else math.nan


def learner_pairs(runs: Sequence[RunCurves]) -> list[tuple[str, str]]:
    """(task, label) of each run under a learner other than PPO whose policy also has a PPO run on
    that task, in the runs' task order and the report's policy order."""
    labels = {(run.env, run.policy) for run in runs}
    envs = dict.fromkeys(run.env for run in runs)
    return [
        (env, label)
        for env in envs
        for label in sorted({p for e, p in labels if e == env}, key=policy_order)
        if label_parts(label)[1] and (env, _ppo_label(label)) in labels
    ]


def learners_table(runs: Sequence[RunCurves]) -> str | None:
    """A markdown table, per task and policy with another learner's run: PPO's row, then each
    other learner's, its average and final reward (mean ± std over seeds) and their share of PPO's;
    then, per learner, on how many tasks its final reward is at least SIMILAR of PPO's. None if no
    policy has runs under two learners."""
    pairs = learner_pairs(runs)
    if not pairs:
        return None
    stats = seed_stats(runs)
    shares = shares_of_ppo(pairs, stats)

    def cells(env: str, label: str) -> list[str]:
        row = []
        for metric in METRICS:
            mean, std, n, _ = stats[(env, metric, label)]
            share = shares.get((env, metric, label), math.nan)
            row += [f"{mean:.1f} ± {std:.1f}" if n else "", "" if math.isnan(share) else f"{share:.0%}"]
        return row

    rows, shown = [], set()
    for env, label in pairs:
        ppo = _ppo_label(label)
        if (env, ppo) not in shown:
            shown.add((env, ppo))
            rows.append([env, ppo, *cells(env, ppo)])
        rows.append([env, label, *cells(env, label)])
    header = ["task", "run"] + [f"{short} {part}" for short in METRICS.values() for part in ("reward", "vs PPO")]
    return (
        "\n".join(table_lines(header, rows))
        + "\n\n"
        + "".join(f"{line}\n\n" for line in similar_counts(pairs, shares))
        + "`vs PPO`: the mean over seeds as a share of the same policy's PPO run on the task (a dash where "
        "PPO's mean is not positive); mean ± std over seeds (pi_jax/analysis/learners.py).\n"
    )


def shares_of_ppo(pairs: Sequence[tuple[str, str]], stats: dict) -> dict[tuple[str, str, str], float]:
    """{(task, metric, label): share_of_ppo of its mean} for each pair and metric of METRICS; stats
    is `seed_stats`' {(task, metric, label): (mean, std, n, ...)}."""
    return {
        (env, metric, label): share_of_ppo(stats[(env, metric, label)][0], stats[(env, metric, _ppo_label(label))][0])
        for env, label in pairs
        for metric in METRICS
    }


def similar_counts(pairs: Sequence[tuple[str, str]], shares: dict[tuple[str, str, str], float]) -> list[str]:
    """One line per learner label: the tasks on which its final reward is at least SIMILAR of PPO's
    (shares: `shares_of_ppo`)."""
    lines = []
    for label in sorted(dict.fromkeys(label for _, label in pairs), key=policy_order):
        measured = [
            share
            for env, other in pairs
            if other == label and not math.isnan(share := shares[(env, "final_reward", label)])
        ]
        if measured:
            lines.append(
                f"final reward of {label} at least {SIMILAR:.0%} of {_ppo_label(label)}'s (PPO's): "
                f"on {sum(s >= SIMILAR for s in measured)} of {len(measured)} tasks"
            )
    return lines
