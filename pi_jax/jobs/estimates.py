"""How fast a sweep's cells train and when the rest will be done: the rate and ETA columns of
`python -m pi_jax.sweep SWEEP --status`.

A cell's rate is its env steps per second, all seeds together, over its run so far (its last
metrics row's env steps over that row's wall seconds; a completed cell's summary). The ETA adds,
over the cells not yet completed, their env steps still to go at the rate of the nearest cell
measured: the cell itself, else a cell of the same task and policy, else of the same task. The
cells of a sweep run one after another (`--parallel 1`, the default), so these times add up.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from pi_jax.jobs.grid import Cell


def rate(cell: Cell, status) -> float | None:
    """Env steps per second of the cell's run so far, all seeds (None before its first metrics)."""
    if not status.env_steps or not status.wall_seconds > 0:
        return None
    return status.env_steps * cell.config.seeds / status.wall_seconds


def duration(seconds: float) -> str:
    """E.g. "2 h 05 min", "12 min"; "-" for NaN."""
    if math.isnan(seconds):
        return "-"
    minutes = round(seconds / 60)
    return f"{minutes // 60} h {minutes % 60:02d} min" if minutes >= 60 else f"{minutes} min"


def estimated_rate(cell: Cell, measured: dict[tuple[str, str], list[float]], own: float | None) -> float | None:
    """The rate the cell's remaining steps will run at: its own, else the mean of the measured cells
    of its task and policy, else of its task; None if none of its task has run."""
    if own is not None:
        return own
    same_policy = measured.get((cell.config.env, cell.config.policy))
    same_task = [r for (env, _), rates in measured.items() if env == cell.config.env for r in rates]
    for rates in (same_policy, same_task):
        if rates:
            return sum(rates) / len(rates)
    return None


def eta_line(cells: Sequence[Cell], statuses: Sequence, rates: Sequence[float | None]) -> str:
    """One line: the wall time so far, and the time the cells not completed need at their estimated
    rates (and how many have no estimate yet); `rates` is each cell's own (`rate`), None where it
    has none."""
    measured: dict[tuple[str, str], list[float]] = {}
    for cell, r in zip(cells, rates):
        if r is not None:
            measured.setdefault((cell.config.env, cell.config.policy), []).append(r)
    spent = sum(s.wall_seconds for s in statuses if not math.isnan(s.wall_seconds))
    to_go, unknown, remaining = 0, 0, 0.0
    for cell, status, own in zip(cells, statuses, rates):
        if status.state == "completed":
            continue
        to_go += 1
        steps_left = max(cell.config.env_steps_per_seed - status.env_steps, 0) * cell.config.seeds
        estimate = estimated_rate(cell, measured, own)
        if estimate is None:
            unknown += 1
        else:
            remaining += steps_left / estimate
    line = f"wall time so far {duration(spent)}"
    if not to_go:
        return line + "; every cell completed"
    line += f"; ETA {duration(remaining)} for the {to_go - unknown} of {to_go} cells to go with a rate measured"
    if unknown:
        line += f" ({unknown} on tasks not yet run: not counted)"
    return line
