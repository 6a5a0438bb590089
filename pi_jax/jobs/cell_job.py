"""One cell's submitit job: its commands (`train.py`, then `evaluate`) as child processes.

`train.py` watches its own training process for stalls (pi_jax.run.supervisor; what a stall is:
pi_jax.run.watchdog), with this job's `stall_minutes`. On SLURM's time-limit or preemption
warning the training process saves and the job is requeued.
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
from pi_jax.run.directory import read_summary
from pi_jax.run.supervisor import STALL_MINUTES

PYTHON_TRAIN = [sys.executable, "-m", "pi_jax.train"]
"""`python train.py` (train.py is a two-line wrapper of pi_jax.train) from any directory."""
PYTHON_EVALUATE = [sys.executable, "-m", "pi_jax.evaluate"]


def commands(cell: Cell, step: str, stall_minutes: float = STALL_MINUTES) -> list[list[str]]:
    """The commands that take a cell from `step` to completed, evaluated (`stall_minutes` 0:
    training unwatched)."""
    train = {"train": cell.train_args, "restart": cell.train_args, "resume": cell.resume_args}
    watch = [] if stall_minutes == STALL_MINUTES else ["--stall-min", f"{stall_minutes:g}"]
    out = [PYTHON_TRAIN + train[step]() + watch] if step in train else []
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
    after its current chunk) and the same job is requeued. `train.py` watches its training
    for stalls (`stall_minutes`; 0: never) and continues it itself.
    """

    def __init__(self, cell: Cell, stall_minutes: float = STALL_MINUTES):
        self.cell = cell
        self.stall_minutes = stall_minutes
        self._child: subprocess.Popen | None = None

    def __getstate__(self):
        return {**self.__dict__, "_child": None}

    def __call__(self) -> str:
        """What happened: the cell's state, and any stalls on the way."""
        check_config(self.cell)
        outcome = self._run_steps()
        stalls = (read_summary(self.cell.run_dir) or {}).get("stalls")
        if outcome == "completed" and stalls:
            times = "once" if stalls == 1 else f"{stalls} times"
            return f"{outcome}; stalled {times}, killed and continued from its last checkpoint"
        return outcome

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
        for command in commands(self.cell, step, self.stall_minutes):
            print(f"pi_jax.sweep: {shown(command)}", flush=True)
            training = command[:3] == PYTHON_TRAIN
            code = self._run(command)
            state = cell_status(self.cell).state
            if training and state == "diverged":
                return state
            if code != 0:
                raise RuntimeError(f"cell {self.cell.name}: {shown(command)} exited with {code}")
            if state != "completed":  # stopped by a signal: it saved, and the next run continues it
                raise RuntimeError(f"cell {self.cell.name}: {shown(command)} stopped before the end ({state})")
        return "completed"

    def _run(self, command: list[str]) -> int:
        """Runs `command` to its end; its exit status."""
        try:  # a cancel that lands just as the child starts still stops it
            self._child = subprocess.Popen(command)
            # Polled rather than a blocking wait(): `checkpoint` runs in a signal handler on this
            # thread, and its own wait() would find a blocking one's lock held.
            while (code := self._child.poll()) is None:
                time.sleep(0.5)
            return code
        except KeyboardInterrupt:  # cancelled: let the run save its checkpoint first
            self._stop_child()
            raise
        finally:
            self._child = None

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
        return submitit.helpers.DelayedSubmission(CellJob(self.cell, self.stall_minutes))


# ----------------------------------------------------------------------------- the command
