"""A run's segments: the part of it that each process trained, for summary.json's `segments`.

A run stopped and resumed is trained by several processes, each with its own clock, compile
and rate: one segment each, oldest first. A process that stops normally (the end, a stop
signal, a NaN) writes summary.json with the segments so far, and the next process adds its
own. A process killed outright (SIGKILL, a machine gone) writes nothing; its segment is rebuilt
from its rows of metrics.csv, whose `wall_seconds` is the clock of the process that wrote the
row, read at the end of the row's chunk.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

SEGMENT_TIMES = ("wall_seconds", "compile_seconds", "env_steps_per_second")


def recorded_segments(previous: dict | None) -> list[dict[str, Any]]:
    """The segments that `previous` (the summary.json the run's last normally stopped process
    wrote; None if none did) records. A summary written before pi_jax recorded segments counts
    as one segment that ends at its `updates`."""
    if not previous:
        return []
    if "segments" in previous:
        return list(previous["segments"])
    if "updates" not in previous:
        return []
    return [{"last_update": previous["updates"], **{k: previous[k] for k in SEGMENT_TIMES if k in previous}}]


def recovered_segments(rows: Sequence[dict[str, float]], steps_per_update: int) -> list[dict[str, Any]]:
    """Segments rebuilt from metrics.csv `rows` (read_metrics' dicts) of processes that left no
    summary.json. A new process starts where the clock (`wall_seconds`) goes back.

    Each segment's `wall_seconds` is its clock at its last row (the time to its last saved
    update; what it trained after that was discarded on resume), and `env_steps_per_second` its
    rate between the ends of its first and last chunk, or over its only chunk (compile included
    there). It has no `compile_seconds`; `recovered` says where it came from. `steps_per_update`
    counts every seed's steps, as summary.json's rate does. Rows without a clock give none."""
    clock = {int(row["update"]): row.get("wall_seconds", float("nan")) for row in rows}
    if not clock or any(math.isnan(value) for value in clock.values()):  # no clock recorded
        return []
    chunks: list[list[float]] = []  # [first update, last update, clock at its end]
    for update in sorted(clock):
        if chunks and clock[update] == chunks[-1][2] and update == chunks[-1][1] + 1:
            chunks[-1][1] = update
        else:
            chunks.append([update, update, clock[update]])
    processes: list[list[list[float]]] = []
    for chunk in chunks:
        if processes and chunk[2] > processes[-1][-1][2]:
            processes[-1].append(chunk)
        else:
            processes.append([chunk])
    return [_recovered(process, steps_per_update) for process in processes]


def _recovered(chunks: list[list[float]], steps_per_update: int) -> dict[str, Any]:
    (first, first_end, first_clock), (_, last, last_clock) = chunks[0], chunks[-1]
    if len(chunks) > 1:
        rate = (last - first_end) * steps_per_update / (last_clock - first_clock)
    else:
        rate = (last - first + 1) * steps_per_update / last_clock
    return {
        "first_update": int(first),
        "last_update": int(last),
        "wall_seconds": last_clock,
        "env_steps_per_second": rate,
        "recovered": "metrics.csv",
    }


def run_segments(
    previous: dict | None, rows: Sequence[dict[str, float]], this: dict[str, Any], steps_per_update: int
) -> list[dict[str, Any]]:
    """Every segment of a run whose latest process's own segment is `this` (it starts at
    `this["first_update"]`): those `previous` records, then those rebuilt from the `rows` of
    metrics.csv that come after them and before `this`, then `this`."""
    recorded = recorded_segments(previous)
    covered = recorded[-1]["last_update"] if recorded else 0
    unrecorded = [row for row in rows if covered < row["update"] < this["first_update"]]
    return [*recorded, *recovered_segments(unrecorded, steps_per_update), this]
