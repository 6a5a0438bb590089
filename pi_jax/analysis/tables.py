"""The Table-1 layout: one row per task, the average and final reward of each policy as mean ±
std over seeds, the paper's values beside ours (`paper_table`, pi_jax/data/paper_table1.csv), PI
in bold where it beats every other policy shown.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from pi_jax.analysis.claims import beats_all, claim_notes
from pi_jax.analysis.markdown import table_lines
from pi_jax.analysis.runs import METRICS, TABLE_POLICIES, RunCurves, policy_order
from pi_jax.config import DATA_DIR, paper_task

PAPER_TABLE = DATA_DIR / "paper_table1.csv"


def paper_table() -> dict[tuple[str, str, str], float]:
    """The paper's Table 1 as {(task, metric, policy): value}, metric "average_reward" or "final_reward"."""
    names = {short: metric for metric, short in METRICS.items()}
    with open(PAPER_TABLE, newline="") as f:
        rows = csv.DictReader(line for line in f if not line.startswith("#"))
        return {
            (row["task"], names[row["metric"]], policy): float(row[policy]) for row in rows for policy in TABLE_POLICIES
        }


def mean_and_std(values: Sequence[float]) -> tuple[float, float, int]:
    """Mean and (population) std of the finite values, and how many there were."""
    finite = np.array([v for v in values if not math.isnan(v)])
    if finite.size == 0:
        return math.nan, math.nan, 0
    return float(finite.mean()), float(finite.std()), int(finite.size)


@dataclasses.dataclass
class Table:
    """The Table-1 layout: task, then average and final reward per policy (and the paper's)."""

    header: list[str]
    rows: list[list[str]]
    bold: set[tuple[int, int]]
    """(row, column) of the cells where PI beats every other policy of the table."""
    notes: list[str]


def seed_stats(runs: Sequence[RunCurves]) -> dict[tuple[str, str, str], tuple[float, float, int, int]]:
    """{(env, metric, policy): (mean, std, seeds with a value, seeds)} over each run's seeds."""
    return {
        (run.env, metric, run.policy): (*mean_and_std(list(getattr(run, metric).values())), len(run.seeds))
        for run in runs
        for metric in METRICS
    }


def table_rows(runs: Sequence[RunCurves], paper: bool = False) -> Table:
    """Mean +- std over seeds of each run's average and final reward, one row per task."""
    policies = sorted(dict.fromkeys(r.policy for r in runs), key=policy_order)
    stats = seed_stats(runs)
    published = paper_table() if paper else {}
    header, columns = ["task"], []
    for metric, short in METRICS.items():
        for p in policies:
            columns.append(("ours", metric, p))
            header.append(f"{short}: {p}")
            if paper and p in TABLE_POLICIES:  # the paper's value right after ours
                columns.append(("paper", metric, p))
                header.append(f"{short}: {p} (paper)")
    rows, bold = [], set()
    for i, env in enumerate(dict.fromkeys(r.env for r in runs)):
        row = [env]
        for source, metric, policy in columns:
            if source == "paper":
                value = published.get((paper_task(env), metric, policy))
                row.append("" if value is None else f"{value:g}")
                continue
            mean, std, n, seeds = stats.get((env, metric, policy), (math.nan, math.nan, 0, 0))
            row.append("" if n == 0 else f"{mean:.1f} ± {std:.1f}" + ("" if n == seeds else f" ({n} seeds)"))
            if (
                policy == "pi"
                and n
                and beats_all(stats, env, metric, [p for p in policies if p != "pi" and "/" not in p])
            ):
                bold.add((i, len(row) - 1))
        rows.append(row)
    notes = claim_notes(stats, published, [r.env for r in runs]) if "pi" in policies else []
    return Table(header, rows, bold, notes)


def markdown_table(table: Table) -> str:
    """The table for reading: each "(paper)" column folded into the cell before it, as
    "ours (paper's)", so that three policies and two metrics make seven columns, not 13."""
    header = table.header
    shown = [j for j, name in enumerate(header) if not name.endswith(" (paper)")]
    paper_column = {j: j + 1 for j in shown if j + 1 < len(header) and header[j + 1].endswith(" (paper)")}

    def cell(i: int, j: int) -> str:
        ours = table.rows[i][j]
        text = f"**{ours}**" if (i, j) in table.bold else (ours or "–")
        paper = table.rows[i][paper_column[j]] if j in paper_column else ""
        return text + (f" ({paper})" if paper else "")

    lines = table_lines([header[j] for j in shown], [[cell(i, j) for j in shown] for i in range(len(table.rows))])
    return "\n".join(lines) + "\n" + ("\nIn parentheses: the paper's value (Table 1).\n" if paper_column else "")
