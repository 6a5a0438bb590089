"""`python train.py` and `python -m pi_jax.sweep` when a training process dies or stalls: train.py
continues a stalled run by itself, the same sweep (or the same command again) continues a cell,
each from its checkpoint to the metrics of a run that was never stopped. Real runs of the tiny
preset, the sweep's through submitit's local executor."""

import json
import os
import pathlib
import re
import signal
import subprocess
import sys
import time

import pytest
from conftest import ROOT, metric_rows, run_sweep, write_sweep

from pi_jax.run.directory import holder, saved_updates

STOPPED_SPEC = dict(base="tiny", steps=64 * 48, set={"checkpoint_every": 2}, grid={"policy": ["pi"]})
"""A cell of 48 tiny updates, checkpointed every 2: long enough to be stopped in the middle."""


@pytest.fixture(scope="module")
def never_stopped(tmp_path_factory) -> pathlib.Path:
    """The STOPPED_SPEC cell run through without a stop: the metrics a stopped one must end with."""
    folder = tmp_path_factory.mktemp("never_stopped")
    path = write_sweep(folder / "whole.yaml", out=str(folder / "whole"), **STOPPED_SPEC)
    result = run_sweep(path)
    assert result.returncode == 0, result.stdout + result.stderr
    return folder / "whole" / "brax-inverted_pendulum-pi"


TRAIN_STOPPED_SPEC = ["train.py", "--config", "tiny", "--steps", str(64 * 48), "--set", "checkpoint_every=2"]
"""STOPPED_SPEC's cell as one train.py command."""


def start_sweep_and_freeze_its_run(path: pathlib.Path, run: pathlib.Path, *options) -> tuple[subprocess.Popen, int]:
    """Starts `python -m pi_jax.sweep PATH`, waits for the run's first checkpoint and freezes
    (SIGSTOP) the process training it, wherever it is; (the sweep, the frozen pid)."""
    return start_and_freeze(["-m", "pi_jax.sweep", str(path), *options], run)


def start_and_freeze(arguments: list[str], run: pathlib.Path) -> tuple[subprocess.Popen, int]:
    """Starts `python ARGUMENTS`, waits for `run`'s first checkpoint and freezes (SIGSTOP) the
    process training it, wherever it is; (the process started, the frozen pid)."""
    process, pid = start_until_first_checkpoint(arguments, run)
    os.kill(pid, signal.SIGSTOP)
    return process, pid


def start_until_first_checkpoint(arguments: list[str], run: pathlib.Path) -> tuple[subprocess.Popen, int]:
    """Starts `python ARGUMENTS` and waits for `run`'s first checkpoint; (the process started,
    the pid of the process training `run`)."""
    process = subprocess.Popen(
        [sys.executable, *arguments],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    deadline = time.monotonic() + 600
    while not saved_updates(run) and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    pid = holder(run)
    assert pid, "the cell finished or never started before it could be stopped"
    return process, pid


def assert_metrics_of_a_run_never_stopped(run: pathlib.Path, never_stopped: pathlib.Path) -> None:
    rows = metric_rows(run)
    keys = [(row[0], row[2]) for row in rows]  # (update, seed)
    assert len(keys) == len(set(keys)) == 48 * 2
    assert rows == metric_rows(never_stopped)


SIGINT_IGNORED = (
    "import runpy, signal, sys; signal.signal(signal.SIGINT, signal.SIG_IGN); "
    "sys.argv = sys.argv[2:]; runpy.run_module(sys.argv[0], run_name='__main__', alter_sys=True)"
)
"""`python -c SIGINT_IGNORED -m MODULE ARGS`: `python -m MODULE ARGS` with SIGINT ignored."""


@pytest.mark.slow
def test_a_sweep_stopped_with_sigterm_saves_its_cell_and_the_same_command_continues_it(tmp_path, never_stopped):
    """`kill` (or Ctrl-C) stops a sweep as a user expects: one message, no traceback, the
    running cell saved and its process gone; the same command again ends with the metrics of a
    run that was never stopped."""
    stopped = write_sweep(tmp_path / "stopped.yaml", out=str(tmp_path / "stopped"), **STOPPED_SPEC)
    run = tmp_path / "stopped" / "brax-inverted_pendulum-pi"
    # Started with SIGINT ignored, as a script's background job or nohup leaves it: the stop
    # cancels each cell's job with SIGINT all the same.
    sweep, _ = start_until_first_checkpoint(["-c", SIGINT_IGNORED, "-m", "pi_jax.sweep", str(stopped)], run)
    sweep.send_signal(signal.SIGTERM)
    output, _ = sweep.communicate(timeout=300)
    assert sweep.returncode == 130, output
    assert "pi_jax.sweep: stopping; each running cell saves a checkpoint after its current chunk" in output
    assert "Traceback" not in output, output
    assert "brax-inverted_pendulum-pi  interrupted" in output  # the status table, after the stop
    assert holder(run) is None and 0 < saved_updates(run)[-1] < 48

    assert run_sweep(stopped).returncode == 0
    assert_metrics_of_a_run_never_stopped(run, never_stopped)


@pytest.mark.slow
def test_a_cell_killed_with_sigkill_continues_from_its_checkpoint(tmp_path, never_stopped):
    """SIGKILL leaves no chance to save: the next invocation resumes from the last checkpoint
    and the run ends with the metrics of a run that was never stopped, row for row."""
    killed = write_sweep(tmp_path / "killed.yaml", out=str(tmp_path / "killed"), **STOPPED_SPEC)
    run = tmp_path / "killed" / "brax-inverted_pendulum-pi"
    first, pid = start_sweep_and_freeze_its_run(killed, run, "--stall-min", "0")
    os.kill(pid, signal.SIGKILL)
    output, _ = first.communicate(timeout=120)
    assert first.returncode == 1, output
    assert "brax-inverted_pendulum-pi: failed" in output
    status = run_sweep(killed, "--status").stdout
    assert "brax-inverted_pendulum-pi  interrupted" in status

    assert run_sweep(killed).returncode == 0
    assert_metrics_of_a_run_never_stopped(run, never_stopped)


@pytest.mark.slow
def test_a_stalled_training_process_is_killed_and_the_cell_continues_in_the_same_sweep(tmp_path, never_stopped):
    """A frozen process stands for XLA's CPU hang (alive, every thread idle, no metrics): the
    watchdog kills it once its metrics have not grown for --stall-min, and the same sweep
    resumes the cell to the metrics of a run that was never stopped."""
    stalled = write_sweep(tmp_path / "stalled.yaml", out=str(tmp_path / "stalled"), **STOPPED_SPEC)
    run = tmp_path / "stalled" / "brax-inverted_pendulum-pi"
    process, pid = start_sweep_and_freeze_its_run(stalled, run, "--stall-min", "0.5")
    output, _ = process.communicate(timeout=600)
    assert process.returncode == 0, output
    log = "".join(
        p.read_text() for p in (tmp_path / "stalled" / ".submitit").glob("*_log.*")
    )  # the stall line is on stderr
    assert f"killed the training process (pid {pid}); continuing from its checkpoint of update" in log
    assert "; stalled once, killed and continued from its last checkpoint; log: " in output
    assert_metrics_of_a_run_never_stopped(run, never_stopped)


@pytest.mark.slow
def test_a_stalled_train_py_run_is_continued_by_itself(tmp_path, never_stopped):
    """A user's `python train.py`: its training process frozen mid-run is killed once its
    metrics have not grown for --stall-min, and the run continues from its checkpoint to the
    metrics of a run that was never stopped."""
    run = tmp_path / "run"
    process, pid = start_and_freeze([*TRAIN_STOPPED_SPEC, "--run-dir", str(run), "--stall-min", "0.5"], run)
    assert pid != process.pid  # train.py watches its training in a child process
    output, _ = process.communicate(timeout=600)
    assert process.returncode == 0, output
    assert re.search(
        f"pi_jax: {re.escape(str(run))} stalled: no new metrics for 3\\d s \\(limit 30 s\\); "
        f"killed the training process \\(pid {pid}\\); "
        f"continuing from its checkpoint of update \\d+ \\(stall 1 of at most 3\\)",
        output,
    ), output
    assert json.loads((run / "summary.json").read_text())["stalls"] == 1
    assert_metrics_of_a_run_never_stopped(run, never_stopped)


@pytest.mark.slow
def test_a_run_that_stalls_more_than_max_stalls_fails_naming_its_last_checkpoint(tmp_path):
    run = tmp_path / "run"
    process, pid = start_and_freeze(
        [*TRAIN_STOPPED_SPEC, "--run-dir", str(run), "--stall-min", "0.5", "--max-stalls", "0"], run
    )
    output, _ = process.communicate(timeout=600)
    assert process.returncode == 1, output
    last = saved_updates(run)[-1]
    line = output.strip().splitlines()[-1]
    assert line.startswith(f"pi_jax: {run} stalled once, more than --max-stalls 0 (the last time: no new metrics")
    assert line.endswith(
        f"killed the training process (pid {pid})); its last checkpoint is update {last}: "
        f"continue it with python train.py --resume {run}"
    )
    assert holder(run) is None  # the frozen process is gone, and the run is free to resume
