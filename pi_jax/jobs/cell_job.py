"""One cell's submitit job: its commands (`train.py`, then `evaluate`) as child processes.

A training process whose `metrics.csv` stops growing (XLA's CPU runtime can hang in a chunk,
every thread idle) is killed after `stall_seconds`, or 20 times the median gap between its
chunks if that is longer, and the cell continues from its last checkpoint, up to MAX_STALLS
times. On SLURM's time-limit or preemption warning the training process saves and the job is
requeued.
"""

from __future__ import annotations

import shlex
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Sequence

from pi_jax.jobs.grid import Cell
from pi_jax.jobs.status import cell_status, check_config, next_step
from pi_jax.run.watchdog import Stalled, Watchdog, file_size, seconds_text

STALL_MINUTES = 15.0
"""Default `--stall-min`: far above the import and compile before a run's first chunk (1-2 min)."""
MAX_STALLS = 3


PYTHON_TRAIN = [sys.executable, "-m", "pi_jax.train"]
"""`python train.py` (train.py is a two-line wrapper of pi_jax.train) from any directory."""
PYTHON_EVALUATE = [sys.executable, "-m", "pi_jax.evaluate"]


def commands(cell: Cell, step: str) -> list[list[str]]:
    """The commands that take a cell from `step` to completed, evaluated."""
    train = {"train": cell.train_args, "restart": cell.train_args, "resume": cell.resume_args}
    out = [PYTHON_TRAIN + train[step]()] if step in train else []
    return out + [PYTHON_EVALUATE + cell.evaluate_args()]


def shown(command: Sequence[str]) -> str:
    """A command as a person would type it from the repository's root."""
    if list(command[:3]) == PYTHON_TRAIN:
        command = ["python", "train.py", *command[3:]]
    elif list(command[:3]) == PYTHON_EVALUATE:
        command = ["python", "-m", "pi_jax.evaluate", *command[3:]]
    return shlex.join(command)


class CellJob:
    """The submitit job of one cell: runs its commands as child processes, in order.

    The next step is read from the directory when the job starts, so a requeued job
    continues from the latest checkpoint. When submitit warns of a time limit or a
    preemption (`checkpoint`), the training process is asked to stop (SIGTERM: it saves
    after its current chunk) and the same job is requeued. A training process that stalls
    (`Watchdog`, `stall_seconds`; None: never) is killed and the cell continued, at most
    `max_stalls` times.
    """

    def __init__(self, cell: Cell, stall_seconds: float | None = STALL_MINUTES * 60, max_stalls: int = MAX_STALLS):
        self.cell = cell
        self.stall_seconds = stall_seconds
        self.max_stalls = max_stalls
        self._child: subprocess.Popen | None = None

    def __getstate__(self):
        return {**self.__dict__, "_child": None}

    def __call__(self) -> str:
        """What happened: the cell's state, and any stalls on the way."""
        check_config(self.cell)
        stalls = 0
        while True:
            try:
                outcome = self._run_steps()
                if stalls:
                    times = "once" if stalls == 1 else f"{stalls} times"
                    return f"{outcome}; stalled {times}, killed and continued from its last checkpoint"
                return outcome
            except Stalled as stall:
                stalls += 1
                if stalls > self.max_stalls:
                    raise RuntimeError(f"cell {self.cell.name}: stalled {stalls} times; the last: {stall}") from None
                print(
                    f"pi_jax.sweep: {self.cell.name}: {stall}; continuing from its last checkpoint "
                    f"(stall {stalls} of at most {self.max_stalls})",
                    flush=True,
                )

    def _run_steps(self) -> str:
        """Takes the cell from what its directory holds to completed and evaluated."""
        status = cell_status(self.cell)
        if status.state == "running":
            return f"running elsewhere (pid {status.pid})"
        step = next_step(self.cell, status)
        if step is None:
            return status.state
        if step == "restart":  # nothing to continue from: a run that stopped before its first checkpoint
            print(f"pi_jax.sweep: {self.cell.run_dir} holds no checkpoint; starting it again", flush=True)
            shutil.rmtree(self.cell.run_dir)
        for command in commands(self.cell, step):
            print(f"pi_jax.sweep: {shown(command)}", flush=True)
            training = command[:3] == PYTHON_TRAIN
            code = self._run(command, watched=training)
            state = cell_status(self.cell).state
            if training and state == "diverged":
                return state
            if code != 0:
                raise RuntimeError(f"cell {self.cell.name}: {shown(command)} exited with {code}")
            if state != "completed":  # stopped by a signal: it saved, and the next run continues it
                raise RuntimeError(f"cell {self.cell.name}: {shown(command)} stopped before the end ({state})")
        return "completed"

    def _run(self, command: list[str], watched: bool) -> int:
        """Runs `command` to its end; Stalled if `watched` and its metrics stop growing."""
        metrics = self.cell.run_dir / "metrics.csv"
        self._child = subprocess.Popen(command)
        watchdog = Watchdog(self.stall_seconds, file_size(metrics), time.monotonic()) if self.stall_seconds else None
        try:
            # Polled rather than a blocking wait(): `checkpoint` runs in a signal handler on this
            # thread, and its own wait() would find a blocking one's lock held.
            while (code := self._child.poll()) is None:
                time.sleep(0.5)
                if watched and watchdog is not None:
                    now = time.monotonic()
                    watchdog.observe(now, file_size(metrics))
                    if watchdog.stalled(now):
                        pid = self._child.pid
                        self._kill_child()
                        raise Stalled(
                            f"no new metrics for {seconds_text(watchdog.quiet_for(now))} "
                            f"(limit {seconds_text(watchdog.limit())}); killed the training process (pid {pid})"
                        )
            return code
        except KeyboardInterrupt:  # cancelled: let the run save its checkpoint first
            self._stop_child()
            raise
        finally:
            self._child = None

    def _kill_child(self) -> None:
        """SIGKILL: a stalled process may not reach Python to handle SIGTERM; its run directory
        keeps its last checkpoint, and the lock goes with the process."""
        self._child.kill()
        self._child.wait()

    def _stop_child(self, timeout: float = 600.0) -> None:
        child = self._child
        if child is not None and child.poll() is None:
            child.send_signal(signal.SIGTERM)
            try:
                child.wait(timeout)
            except subprocess.TimeoutExpired:
                pass

    def checkpoint(self):
        """Called by submitit on a time limit or preemption warning, before it requeues the job.

        The warning may come more than once (SLURM signals every step of the job); the job is
        about to end, so later ones are ignored rather than handled inside this one.
        """
        import submitit

        signal.signal(submitit.JobEnvironment._usr_sig(), signal.SIG_IGN)
        self._stop_child()
        return submitit.helpers.DelayedSubmission(CellJob(self.cell, self.stall_seconds, self.max_stalls))


# ----------------------------------------------------------------------------- the command
