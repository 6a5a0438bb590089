"""A report folder from run directories: the learning curves, the Table-1 table (markdown and
CSV), the aggregates across tasks and the evaluation table (`write_report`; the command is
`python -m pi_jax.report`).
"""

from __future__ import annotations

import csv
import pathlib
from collections.abc import Sequence
from typing import Any

from pi_jax.analysis.aggregate_report import write_aggregates
from pi_jax.analysis.branch_report import write_branches
from pi_jax.analysis.curves import colours, plot_learning_curves
from pi_jax.analysis.evaluation_report import read_evaluations, write_evaluation
from pi_jax.analysis.learners import learners_table
from pi_jax.analysis.peers import peers_table
from pi_jax.analysis.random_scores import RANDOM_SCORES, read_random_scores
from pi_jax.analysis.runs import (
    in_table_order,
    load_run,
    physics_notes,
    policy_order,
    version_notes,
    with_variant_labels,
)
from pi_jax.analysis.tables import markdown_table, paper_table, table_rows
from pi_jax.analysis.update_sizes import WINDOW, kl_table, run_window_means, updates_table
from pi_jax.errors import UserError


def write_report(
    run_dirs: Sequence[str | pathlib.Path],
    out_dir: str | pathlib.Path,
    paper: bool = False,
    smooth: float | None = None,
    band: str = "std",
    random_scores: str | pathlib.Path = RANDOM_SCORES,
    update_window: tuple[int, int] = WINDOW,
    improvement: Sequence[str] = ("pi",),
) -> dict[str, Any]:
    """Writes learning_curves.png, table1.md, table1.csv, peers.md (with `paper`, where a task has
    published PPO at 1M steps) and (where the runs allow, see
    pi_jax.analysis.aggregate_report) aggregate.md and aggregate.png, evaluation.md (where a run has
    an eval.json), branches.md (where a PI run's eval.json has its branches alone,
    pi_jax.analysis.branch_report), updates.md and kl.md (where a run is long enough, pi_jax.analysis.update_sizes) and
    learners.md (where a policy has runs under PPO and another learner, pi_jax.analysis.learners) to
    `out_dir`; returns paths, table,
    aggregates and notes (`claims`: PI against SCN and MLP, task by task, beside the paper's
    with `paper`; `peers`: with `paper`, the Gymnasium tasks at 1M steps beside published PPO).
    `smooth`: the curves' smoothing window in env steps (None: `default_window`;
    0: raw); `band`: one of BANDS; `random_scores`: the CSV of untrained-policy returns;
    `update_window`: the updates (first, last) that updates.md averages; `improvement`: the
    policies (labels, e.g. "pi[balanced]") whose probability of beating each other policy
    aggregate.md gives. Raises UserError when one of them has no runs."""
    runs = in_table_order(with_variant_labels([load_run(d) for d in run_dirs]))
    policies = sorted(dict.fromkeys(r.policy for r in runs), key=policy_order)
    for challenger in improvement:
        if challenger not in policies:
            raise UserError(f"--improvement: no runs of policy {challenger!r} among {', '.join(policies)}")
    notes = [n for r in runs for n in r.notes] + version_notes(runs) + physics_notes(runs)
    for env in dict.fromkeys(r.env for r in runs):
        lengths = {int(r.env_steps[-1]) if len(r.env_steps) else 0 for r in runs if r.env == env}
        if len(lengths) > 1:
            notes.append(
                f"{env}: runs of unequal length ({', '.join(map(str, sorted(lengths)))} steps per seed); "
                "each curve ends where its run does, and average rewards cover different spans"
            )
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    table = table_rows(runs, paper)
    peers = peers_table(runs) if paper else None
    (out_dir / "table1.md").write_text(
        markdown_table(table)
        + "".join(f"\n{claim}\n" for claim in table.notes)
        + "".join(f"\nNote: {n}\n" for n in notes)
    )
    if peers:
        (out_dir / "peers.md").write_text(peers)
    with open(out_dir / "table1.csv", "w", newline="") as f:
        csv.writer(f).writerows([table.header, *table.rows])
    means = run_window_means(runs, update_window)  # every run's metrics.csv, read once for both tables
    updates = updates_table(runs, means, update_window)
    if updates:
        (out_dir / "updates.md").write_text(updates)
        (out_dir / "kl.md").write_text(kl_table(means, update_window))
    learners = learners_table(runs)
    if learners:
        (out_dir / "learners.md").write_text(learners)
    window = plot_learning_curves(runs, out_dir / "learning_curves.png", smooth, band)
    floors = read_random_scores(random_scores)  # read once for the aggregates and branches.md
    aggregates, aggregate_notes = write_aggregates(
        runs, out_dir, policies, paper_table(), colours(policies), floors, challengers=improvement
    )
    evaluated = read_evaluations(runs)  # every eval.json, read once for evaluation.md and branches.md
    notes += aggregate_notes
    return {
        "aggregates": aggregates,
        "evaluation": write_evaluation(evaluated, out_dir),
        "branches": write_branches(evaluated, out_dir, floors),
        "smoothing_window": window,
        "png": out_dir / "learning_curves.png",
        "markdown": out_dir / "table1.md",
        "csv": out_dir / "table1.csv",
        "header": table.header,
        "rows": table.rows,
        "bold": table.bold,
        "table": table,
        "claims": table.notes,
        "peers": out_dir / "peers.md" if peers else None,
        "updates": out_dir / "updates.md" if updates else None,
        "kl": out_dir / "kl.md" if updates else None,
        "learners": out_dir / "learners.md" if learners else None,
        "notes": notes,
    }
