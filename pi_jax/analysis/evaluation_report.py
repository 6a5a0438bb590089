"""The report's evaluation.md: each run's evaluation (its eval.json, from
`python -m pi_jax.evaluate`), the whole policy and, for a `pi` run, each branch of it alone.

This is the paper's branch ablation in one table: a row of a trained PI policy gives its
linear branch acting alone in the "linear branch alone" column, and the row of a `linear`
policy trained on its own gives that policy in the "whole policy" column, so the two compare.
Runs evaluated in Gymnasium too (`--gymnasium`) get a second table: the whole policy in pi_jax
(on the physics the run trained on: MJX, or C MuJoCo in float32), in Gymnasium itself (C MuJoCo,
float64), and the share of its pi_jax return it keeps there.
"""

from __future__ import annotations

import json
import pathlib
from collections.abc import Sequence
from typing import Any

from pi_jax.analysis.markdown import table_lines
from pi_jax.config import POLICY_BRANCHES

BRANCH_COLUMNS = {"all": "whole policy", **{b: f"{b} branch alone" for b in POLICY_BRANCHES["pi"]}}
"""eval.json's branch names and the columns that show them."""


def read_evaluation(run_dir: pathlib.Path) -> dict[str, Any] | None:
    """The run's eval.json, or None where it has none."""
    path = pathlib.Path(run_dir) / "eval.json"
    return json.loads(path.read_text()) if path.is_file() else None


def read_evaluations(runs: Sequence[Any]) -> list[tuple[Any, dict[str, Any]]]:
    """(run, eval.json) for each of `runs` (RunCurves) that has an eval.json, in their order: what
    evaluation.md and branches.md are written from, read once for both."""
    return [(run, e) for run in runs if (e := read_evaluation(run.run_dir)) is not None]


def evaluation_rows(evaluated: Sequence[tuple[Any, dict[str, Any]]]) -> tuple[list[str], list[list[str]]]:
    """(header, rows) of (run, eval.json) pairs: the run's task and label, then per branch the
    mean ± std over seeds of each seed's mean return ("" where the run has no such branch)."""
    branches = [b for b in BRANCH_COLUMNS if any(b in e["branches"] for _, e in evaluated)]
    header = ["task", "policy", *(BRANCH_COLUMNS[b] for b in branches), "episodes per seed"]
    rows = []
    for run, e in evaluated:
        cells = [mean_std(e["branches"][b]) if b in e["branches"] else "" for b in branches]
        rows.append([run.env, run.policy, *cells, str(e["episodes_per_seed"])])
    return header, rows


def mean_std(result: dict[str, Any]) -> str:
    """eval.json's {"mean", "std"} over seeds as `1957.0 ± 1039.0`."""
    return f"{result['mean']:.1f} ± {result['std']:.1f}"


def transfer_rows(evaluated: Sequence[tuple[Any, dict[str, Any]]]) -> tuple[list[str], list[list[str]]]:
    """(header, rows) of the (run, eval.json) pairs evaluated in Gymnasium: the physics pi_jax
    evaluated on, the whole policy's return there and in Gymnasium (mean ± std over seeds) and the
    share of the first kept in the second. An eval.json without `physics` is from before C MuJoCo
    ran the Gymnasium tasks, on MJX."""
    header = ["task", "policy", "physics", "in pi_jax", "Gymnasium (C MuJoCo)", "kept"]
    rows = [
        [
            run.env,
            run.policy,
            e.get("physics", "mjx"),
            mean_std(e["branches"]["all"]),
            mean_std(e["gymnasium"]),
            _kept(e["branches"]["all"], e["gymnasium"]["mean"]),
        ]
        for run, e in evaluated
        if "gymnasium" in e
    ]
    return header, rows


def _kept(ours: dict[str, Any], gymnasium_mean: float) -> str:
    """The Gymnasium return as a share of pi_jax's (eval.json's {"mean", "std"} over seeds).
    Empty where pi_jax's return is not positive (Reacher's are negative), as a share of it would
    read backwards (a better return, a smaller share), and where it is within its spread over
    seeds of zero (a policy that learnt nothing), as a share of noise says nothing."""
    return f"{100 * gymnasium_mean / ours['mean']:.0f}%" if ours["mean"] > ours["std"] else ""


def write_evaluation(evaluated: Sequence[tuple[Any, dict[str, Any]]], out_dir: pathlib.Path) -> pathlib.Path | None:
    """Writes out_dir/evaluation.md where any run has an eval.json; returns its path, else None.
    `evaluated`: the report's (run, eval.json) pairs in table order (`read_evaluations`)."""
    if not evaluated:
        return None
    header, rows = evaluation_rows(evaluated)
    lines = table_lines(header, rows)
    transfer_header, transfers = transfer_rows(evaluated)
    transfer = (
        "\n\nIn Gymnasium itself, the same saved policies (`python -m pi_jax.evaluate RUN_DIR --gymnasium`):\n\n"
        + "\n".join(table_lines(transfer_header, transfers))
        + "\n\nkept: the Gymnasium return over pi_jax's, where pi_jax's is positive and above its std over seeds."
        if transfers
        else ""
    )
    actions = " and ".join(sorted({"deterministic" if e["deterministic"] else "stochastic" for _, e in evaluated}))
    path = out_dir / "evaluation.md"
    path.write_text(
        "\n".join(lines) + f"\n\nReturn of full episodes of the saved policy ({actions} actions), mean ± std "
        "over seeds of each seed's mean (`python -m pi_jax.evaluate RUN_DIR --branch all`)." + transfer + "\n"
    )
    return path
