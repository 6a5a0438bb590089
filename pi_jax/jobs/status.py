"""What a cell's directory holds (`cell_status`: pending, running, interrupted, completed or
diverged, with its progress and final reward), whether it may be continued (`check_config`),
and what it needs next (`next_step`).
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from collections.abc import Sequence

from pi_jax import config as config_lib
from pi_jax.config import ConfigError
from pi_jax.jobs import estimates
from pi_jax.jobs.grid import Cell
from pi_jax.run.directory import LOCK_FILE, holder, load_run_config, read_metrics, read_summary, saved_updates

STATES = ("pending", "running", "interrupted", "completed", "diverged")


@dataclasses.dataclass(frozen=True)
class CellStatus:
    state: str
    """One of STATES."""
    env_steps: int
    """Env steps per seed with metrics written."""
    final_reward: float
    """Mean over seeds: the summary's final reward, or (unfinished) each seed's latest return."""
    evaluated: bool
    resumable: bool
    """Holds a checkpoint to continue from."""
    pid: int | None = None
    """The process training it, when running."""
    wall_seconds: float = math.nan
    """The run's wall time at its last metrics row (NaN before the first)."""


def _has_files(run_dir: pathlib.Path) -> bool:
    return run_dir.is_dir() and any(p.name != LOCK_FILE for p in run_dir.iterdir())


def _progress(run_dir: pathlib.Path) -> tuple[int, float, float]:
    """(env steps per seed, mean over seeds of each seed's latest return, wall seconds at the last
    row) from metrics.csv."""
    try:
        rows = read_metrics(run_dir)
    except (OSError, ValueError, KeyError):
        return 0, math.nan, math.nan
    latest = {}
    for row in rows:
        if not math.isnan(row["episode_return"]):
            latest[row["seed"]] = row["episode_return"]
    steps = int(max((row["env_steps"] for row in rows), default=0))
    wall = float(rows[-1].get("wall_seconds", math.nan)) if rows else math.nan
    return steps, (sum(latest.values()) / len(latest) if latest else math.nan), wall


def cell_status(cell: Cell) -> CellStatus:
    """What the cell's directory holds now."""
    run_dir = cell.run_dir
    pid = holder(run_dir)
    if not _has_files(run_dir):
        return CellStatus("running" if pid else "pending", 0, math.nan, False, False, pid)
    steps, latest, wall = _progress(run_dir)
    summary = read_summary(run_dir)
    resumable = bool(saved_updates(run_dir))
    evaluated = (run_dir / "eval.json").is_file()
    if pid is not None:
        return CellStatus("running", steps, latest, evaluated, resumable, pid, wall)
    if summary is not None and summary.get("status") == "diverged":
        return CellStatus("diverged", steps, _final(summary), evaluated, resumable, None, wall)
    if (
        summary is not None
        and summary.get("status") == "completed"
        and summary.get("env_steps_per_seed", 0) >= cell.config.env_steps_per_seed
    ):
        wall = float(summary.get("wall_seconds", wall))
        return CellStatus("completed", steps, _final(summary), evaluated, resumable, None, wall)
    return CellStatus("interrupted", steps, latest, evaluated, resumable, None, wall)


def _final(summary: dict) -> float:
    value = (summary.get("mean") or {}).get("final_reward")
    return math.nan if value is None else float(value)


def check_config(cell: Cell) -> None:
    """ConfigError if the cell's directory holds a run of another config. Where neither the sweep
    nor its base preset names the physics, a run keeps the one it started on (as `--resume` does)."""
    if not (cell.run_dir / "config.yaml").is_file():
        return
    saved = load_run_config(cell.run_dir)
    keys = config_lib.FIELDS
    if "physics" not in cell.values and config_lib.load(cell.base).physics is None:
        keys = [key for key in keys if key != "physics"]
    key = config_lib.first_conflict(saved, cell.config, keys)  # the rule of --resume
    if key:
        raise ConfigError(
            f"cell {cell.name}: {str(cell.run_dir)!r} holds a run with {key}={getattr(saved, key)!r}, "
            f"but the sweep asks for {key}={getattr(cell.config, key)!r}; "
            "move that directory away or change the sweep's 'out'"
        )


def next_step(cell: Cell, status: CellStatus) -> str | None:
    """What running the cell does now: train, resume, restart, evaluate, or None (nothing)."""
    if status.state == "pending":
        return "train"
    if status.state == "interrupted":
        return "resume" if status.resumable else "restart"
    if status.state == "completed" and not status.evaluated:
        return "evaluate"
    return None


# ----------------------------------------------------------------------------- the job


def _state_label(status: CellStatus) -> str:
    """The state as the table shows it: a running cell's process, and an interrupted cell that
    will start again from nothing (its metrics but no checkpoint, as a fresh clone of committed
    results has), so that no one reads its progress as kept."""
    if status.state == "running":
        return f"running (pid {status.pid})"
    if status.state == "interrupted" and not status.resumable:
        return "interrupted (no checkpoint: restarts)"
    return status.state


def status_table(cells: Sequence[Cell]) -> str:
    """A table of every cell: state, env steps per seed done/target, final reward so far, eval,
    wall time and env steps/s (all seeds); then the counts of each state and the ETA of the rest
    (`pi_jax.jobs.estimates`)."""
    rows = [("cell", "state", "env steps/seed", "final reward", "eval", "wall", "env steps/s")]
    statuses = [cell_status(cell) for cell in cells]  # each reads the cell's metrics.csv: once
    rates = [estimates.rate(cell, status) for cell, status in zip(cells, statuses)]
    for cell, status, rate in zip(cells, statuses, rates):
        state = _state_label(status)
        reward = "-" if math.isnan(status.final_reward) else f"{status.final_reward:.1f}"
        rows.append(
            (
                cell.name,
                state,
                f"{status.env_steps:,}/{cell.config.env_steps_per_seed:,}",
                reward,
                "yes" if status.evaluated else "-",
                estimates.duration(status.wall_seconds),
                "-" if rate is None else f"{rate:,.0f}",
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = [
        "  ".join(text.ljust(w) if i < 2 else text.rjust(w) for i, (text, w) in enumerate(zip(row, widths)))
        for row in rows
    ]
    counts = {s: sum(status.state == s for status in statuses) for s in STATES}
    summary = ", ".join(f"{n} {s}" for s, n in counts.items() if n)
    return "\n".join(lines + ["", summary, estimates.eta_line(cells, statuses, rates)])


def planned(cells: Sequence[Cell]) -> list[tuple[Cell, str]]:
    """(cell, next step) of every cell that has something to do, in the sweep's order."""
    out = []
    for cell in cells:
        status = cell_status(cell)
        step = None if status.state == "running" else next_step(cell, status)
        if step is not None:
            out.append((cell, step))
    return out
