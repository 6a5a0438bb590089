"""Where cells run: submitit's local executor (subprocesses of this machine, `parallel` at a
time, `run_local` reporting each as it ends) or its SLURM executor (one job array).
"""

from __future__ import annotations

import contextlib
import math
import os
import pathlib
import signal
import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any

from pi_jax.config import ConfigError
from pi_jax.errors import first_line
from pi_jax.jobs.cell_job import CellJob
from pi_jax.jobs.grid import Cell
from pi_jax.jobs.status import cell_status
from pi_jax.run.directory import holder


def make_executor(kind: str, folder: pathlib.Path, parallel: int, timeout_min: int, slurm: Mapping[str, Any]):
    """A submitit executor: local subprocesses, or a SLURM array of `parallel` at a time."""
    import submitit

    executor = submitit.AutoExecutor(folder=folder, cluster=kind, slurm_max_num_timeout=100)
    params: dict[str, Any] = {"timeout_min": timeout_min, "name": "pi_jax.sweep"}
    if kind == "slurm":
        params["slurm_array_parallelism"] = parallel
        params.update({f"slurm_{key}": value for key, value in slurm.items()})
    try:
        executor.update_parameters(**params)
    except (ValueError, TypeError) as error:
        raise ConfigError(f"--slurm: {first_line(error)}") from None
    return executor


def run_local(
    executor, todo: Sequence[tuple[Cell, str]], parallel: int, stall_minutes: float, poll_seconds: float = 2.0
) -> None:
    """Runs the cells `parallel` at a time, reporting each as it starts and ends."""
    waiting = list(todo)
    running: list[tuple[Cell, Any]] = []
    finished = 0
    try:
        while waiting or running:
            while waiting and len(running) < parallel:
                cell, step = waiting.pop(0)
                with _stderr_to(pathlib.Path(executor.folder) / CONTROLLER_LOG), _interruptible_children():
                    job = executor.submit(CellJob(cell, stall_minutes))
                running.append((cell, job))
                print(
                    f"pi_jax.sweep: [{finished + len(running)}/{len(todo)}] {cell.name}: {step} "
                    f"(log: {job.paths.stdout})",
                    flush=True,
                )
            time.sleep(poll_seconds)
            for cell, job in [r for r in running if r[1].done()]:
                running.remove((cell, job))
                finished += 1
                print(f"pi_jax.sweep: {cell.name}: {_outcome(cell, job)}", flush=True)
    except KeyboardInterrupt:
        print(
            "\npi_jax.sweep: stopping; each running cell saves a checkpoint after its current chunk "
            "(Ctrl-C again to stop at once). Run the same command to continue.",
            file=sys.stderr,
            flush=True,
        )
        for _, job in running:
            job.cancel()
        wait_until_saved([cell for cell, _ in running])
        raise


CONTROLLER_LOG = "controllers.err"
"""Where, in the executor's folder, submitit's local job controllers write their stderr."""


@contextlib.contextmanager
def _stderr_to(path: pathlib.Path):
    """This process's stderr (file descriptor 2) into `path` meanwhile, and so that of every
    child started meanwhile.

    A local job's controller (`submitit.local._local`) ends with a KeyboardInterrupt traceback
    when the job is cancelled, as every stop cancels it; the cells' own output goes to their
    logs, so the controller's belongs in a file of its own, not under the sweep's messages.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(path, "ab") as log:
            os.dup2(log.fileno(), 2)
        yield
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(saved)


@contextlib.contextmanager
def _interruptible_children():
    """SIGINT not ignored by the children started meanwhile, even where this process ignores it.

    A stop cancels each local job with SIGINT (submitit's `LocalJob.cancel`), which a process
    started with SIGINT ignored never sees: a sweep run in the background of a script, or under
    nohup, would wait for ever on cells that never stop. A handler, unlike SIG_IGN, is not inherited.
    """
    previous = signal.getsignal(signal.SIGINT)
    if previous is not signal.SIG_IGN:
        yield
        return
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _outcome(cell: Cell, job) -> str:
    status = cell_status(cell)
    reward = "" if math.isnan(status.final_reward) else f", final reward {status.final_reward:.1f}"
    try:
        result = job.result()
    except Exception as error:  # submitit's error holds the job's traceback; its last line says why
        lines = [line for line in str(error).splitlines() if line.strip()] or ["unknown error"]
        reason = lines[-1].strip().removeprefix("RuntimeError: ")
        return f"failed ({reason}); {status.state}{reward}; log: {job.paths.stdout}"
    _, _, note = str(result).partition("; ")  # CellJob's account past the state, e.g. a stall
    return f"{status.state}{reward}" + (f"; {note}; log: {job.paths.stdout}" if note else "")


def wait_until_saved(cells: Sequence[Cell]) -> None:
    """Waits until no process trains any of `cells` (they save, then release their lock)."""
    while any(holder(cell.run_dir) is not None for cell in cells):
        time.sleep(0.5)
