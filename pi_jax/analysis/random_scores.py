"""The random-policy scores, the floor of the normalised scores: pi_jax/data/random_scores.csv.

Measured by `python -m pi_jax.random_scores`; read by the aggregates of `python -m pi_jax.report`.
"""

from __future__ import annotations

import csv
import pathlib

from pi_jax.config import DATA_DIR, TASKS, ConfigError
from pi_jax.errors import first_line

RANDOM_SCORES = DATA_DIR / "random_scores.csv"


def read_random_scores(path: str | pathlib.Path = RANDOM_SCORES) -> dict[str, float]:
    """{task: mean return of an untrained policy} from the data file."""
    try:
        with open(path, newline="") as f:
            rows = csv.DictReader(line for line in f if not line.startswith("#"))
            return {row["task"]: float(row["random"]) for row in rows}
    except (OSError, KeyError, ValueError) as error:
        raise ConfigError(f"cannot read random-policy scores from {str(path)!r}: {first_line(error)}") from None


def with_new_scores(path: pathlib.Path, rows: list[dict]) -> list[dict]:
    """The rows of the data file at `path` (if any), each task in `rows` replaced or added:
    measuring some tasks keeps the others' scores. Ordered as config.TASKS, then the rest."""
    old = []
    if path.exists():
        with open(path, newline="") as f:
            old = [
                {**row, "episodes": row["episodes_per_seed"]}
                for row in csv.DictReader(line for line in f if not line.startswith("#"))
            ]
    merged = {row["task"]: row for row in old} | {row["task"]: row for row in rows}
    order = {task: i for i, task in enumerate(TASKS)}
    return sorted(merged.values(), key=lambda row: order.get(row["task"], len(order)))


def write_random_scores(path: pathlib.Path, rows: list[dict]) -> None:
    """The data file: a comment naming the command, then task, random (mean), std, episodes."""
    lines = [
        "# The return of an untrained, stochastic mlp policy (paper preset) per task: the floor of",
        "# the normalised scores in `python -m pi_jax.report`. Measured by `python -m pi_jax.random_scores`.",
        "task,random,std,seeds,episodes_per_seed",
        *(f"{r['task']},{float(r['random']):.2f},{float(r['std']):.2f},{r['seeds']},{r['episodes']}" for r in rows),
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
