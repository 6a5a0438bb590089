"""When a training process has stalled: its metrics file stops growing.

A compiled program can hang on the CPU (the process alive, every thread idle, the main thread
waiting on a buffer forever; the hangs met so far: docs/xla-hangs.md). Nothing in the process
can notice; its parent can, by
watching RUN_DIR/metrics.csv, which grows after every chunk. `train.py` watches its training
process so (pi_jax.run.supervisor), kills it when it stalls and continues the run from its last
checkpoint.
"""

from __future__ import annotations

import dataclasses
import pathlib

STALL_FACTOR = 20.0
"""A stall is also this many times the median gap between chunks, when that is longer."""
COMPILE_SECONDS = 15 * 60.0
"""Allowed before the first chunk's rows, which follow the compile (a minute or several; more on a
busy machine), however short the floor: a short --stall-min must not kill a compile."""


@dataclasses.dataclass
class Watchdog:
    """Tells when a training process has stopped making progress.

    Progress is `metrics.csv` growing, which it does after every chunk (a few seconds to a
    minute). The process has stalled when nothing grew for longer than `limit()`: `floor`
    seconds, or `factor` times the median gap between its chunks if that is longer. Until the
    file has changed twice (a new run's header, then its first chunk; a resumed run's first two
    chunks), the compile is in that time, so the limit is at least `compile_seconds`; then,
    until one gap between two chunks has been seen, the floor alone holds.

    The gap that ends at the file's second change is not counted: a new run writes the header
    (a resumed one drops the rows after its checkpoint) before it compiles, so that gap holds
    the compile (a minute or two), not a chunk.
    """

    floor: float
    size: int
    """The file's size when last seen (-1: no file)."""
    last_change: float
    """When the process started or the file last changed (seconds, a monotonic clock)."""
    factor: float = STALL_FACTOR
    compile_seconds: float = COMPILE_SECONDS
    gaps: list[float] = dataclasses.field(default_factory=list)
    """Seconds between consecutive changes of the file, the first of them ending at its third change."""
    changes: int = 0

    def observe(self, now: float, size: int) -> None:
        """Records the file's size at time `now`."""
        if size == self.size:
            return
        if self.changes >= 2:
            self.gaps.append(now - self.last_change)
        self.changes += 1
        self.size, self.last_change = size, now

    def limit(self) -> float:
        """Seconds without progress that count as a stall."""
        if self.changes < 2:
            return max(self.floor, self.compile_seconds)
        if not self.gaps:
            return self.floor
        median = sorted(self.gaps)[len(self.gaps) // 2]
        return max(self.floor, self.factor * median)

    def quiet_for(self, now: float) -> float:
        return now - self.last_change

    def stalled(self, now: float) -> bool:
        return self.quiet_for(now) > self.limit()


class Stalled(Exception):
    """A training process made no progress for too long and was killed."""


def file_size(path: pathlib.Path) -> int:
    """The file's size in bytes; -1 if there is none."""
    try:
        return path.stat().st_size
    except OSError:
        return -1


def seconds_text(seconds: float) -> str:
    """Seconds as a person reads them: 40 s, 15.0 min."""
    return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.0f} s"
