"""The report's branches.md: each branch of a trained PI policy acting alone, as a share of the
whole policy's return, and beside the same branch trained as a policy of its own.

The share is of the gain over an untrained policy, (branch - random) / (whole - random), with the
random-policy return of pi_jax/data/random_scores.csv: a plain ratio of returns would read
backwards where returns are negative (Reacher's, HalfCheetah's early ones) and would credit a
branch with what an untrained policy scores anyway (Humanoid's reward for staying alive). A share
above 100% is a branch that does better alone than inside the whole policy.

The second table is the paper's branch ablation: the linear, nonlinear and LSTM branches of the
report's `pi` runs evaluated alone beside the `linear`, `nonlinear` and `lstm` runs of the same
task (each trained on its own, under the same protocol). It compares runs labelled exactly `pi`
and exactly the branch's name, so an ablation report of one preset pairs them; a report whose
runs mix presets labels them apart ("pi[balanced]") and pairs none.
"""

from __future__ import annotations

import pathlib
from collections.abc import Mapping, Sequence
from typing import Any

from pi_jax.analysis.evaluation_report import mean_std
from pi_jax.analysis.markdown import table_lines
from pi_jax.config import POLICY_BRANCHES

PI_BRANCHES = POLICY_BRANCHES["pi"]


def kept_share(branch_mean: float, whole: Mapping[str, float], random: float) -> float | None:
    """(branch_mean - random) / (whole mean - random), or None where the whole policy's gain over
    an untrained one is not above its std over seeds (a share of noise says nothing).
    `whole`: eval.json's {"mean", "std"} over seeds."""
    gain = whole["mean"] - random
    return (branch_mean - random) / gain if gain > whole["std"] else None


def _share(value: float | None) -> str:
    return "" if value is None else f"{100 * value:.0f}%"


def share_rows(
    evaluated: Sequence[tuple[Any, dict[str, Any]]], random_scores: Mapping[str, float]
) -> tuple[list[str], list[list[str]]]:
    """(header, rows) of the (run, eval.json) pairs whose eval.json has a PI branch alone and whose
    task has a random score: task, policy, the whole policy's return (mean ± std over seeds), then
    each branch's kept share."""
    header = ["task", "policy", "whole policy", *(f"{b} branch alone keeps" for b in PI_BRANCHES)]
    rows = []
    for run, e in evaluated:
        branches = e["branches"]
        if run.env not in random_scores or not any(b in branches for b in PI_BRANCHES):
            continue
        random = random_scores[run.env]
        shares = [
            _share(kept_share(branches[b]["mean"], branches["all"], random)) if b in branches else ""
            for b in PI_BRANCHES
        ]
        rows.append([run.env, run.policy, mean_std(branches["all"]), *shares])
    return header, rows


def ablation_rows(evaluated: Sequence[tuple[Any, dict[str, Any]]]) -> tuple[list[str], list[list[str]]]:
    """(header, rows) of the paper's comparison: for each task with a `pi` run and a run of a
    policy named after one of PI's branches, that branch of the trained PI alone and that policy
    trained alone (mean ± std over seeds of each seed's mean return)."""
    by_label = {(run.env, run.policy): e for run, e in evaluated}
    header = ["task", "branch", "in the trained PI, alone", "trained on its own"]
    rows = []
    for env in dict.fromkeys(run.env for run, _ in evaluated):
        pi = by_label.get((env, "pi"))
        if pi is None:
            continue
        for branch in PI_BRANCHES:
            alone = by_label.get((env, branch))
            if alone is not None and branch in pi["branches"]:
                rows.append([env, branch, mean_std(pi["branches"][branch]), mean_std(alone["branches"]["all"])])
    return header, rows


def write_branches(
    evaluated: Sequence[tuple[Any, dict[str, Any]]], out_dir: pathlib.Path, random_scores: Mapping[str, float]
) -> pathlib.Path | None:
    """Writes out_dir/branches.md where any run's eval.json has a PI branch evaluated alone;
    returns its path, else None. `evaluated`: the report's (run, eval.json) pairs in table order
    (pi_jax.analysis.evaluation_report.read_evaluations); `random_scores`: {task: untrained
    policy's return}."""
    header, rows = share_rows(evaluated, random_scores)
    if not rows:
        return None
    text = "\n".join(table_lines(header, rows)) + (
        "\n\nkeeps: the branch acting alone, as a share of the whole policy's gain over an untrained policy, "
        "(branch - random) / (whole - random), with the means over seeds (pi_jax/data/random_scores.csv); "
        "empty where the whole policy's gain is not above its std over seeds. Above 100%: the branch does "
        "better alone than inside the whole policy.\n"
    )
    ablation_header, ablations = ablation_rows(evaluated)
    if ablations:
        text += (
            "\n"
            + "\n".join(table_lines(ablation_header, ablations))
            + "\n\nEach branch of the trained `pi` policy acting alone, beside the policy of that branch alone "
            "trained under the same protocol (its whole policy), mean ± std over seeds of each seed's mean "
            "return (`python -m pi_jax.evaluate RUN_DIR --branch all`).\n"
        )
    path = out_dir / "branches.md"
    path.write_text(text)
    return path
