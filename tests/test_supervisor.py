"""pi_jax.run.supervisor on small child processes of its own (no training): a child whose metrics
stop growing is killed and the run continued, at most `max_stalls` times; exit statuses and stop
signals pass through. train.py's real runs, frozen mid-chunk: tests/test_sweep_stops.py."""

import json
import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from conftest import ROOT

from pi_jax.run.supervisor import Commands, RunStalled, _Watcher, supervise


def python(code: str, *args) -> list[str]:
    return [sys.executable, "-c", textwrap.dedent(code), *map(str, args)]


NEVER_WRITES = python(
    """
    import pathlib, sys, time
    run = pathlib.Path(sys.argv[1])
    run.mkdir(exist_ok=True)
    with open(run / "started", "a") as f:
        f.write("x")
    time.sleep(600)
    """,
)
FINISHES = python(
    """
    import json, pathlib, sys
    pathlib.Path(sys.argv[1], "summary.json").write_text(json.dumps({"status": "completed"}))
    """,
)


def test_a_child_that_writes_no_metrics_is_killed_and_started_again_until_max_stalls(tmp_path):
    run = tmp_path / "run"
    lines = []
    commands = Commands(first=[*NEVER_WRITES, run], again=[*FINISHES, run], fresh=True)
    with pytest.raises(RunStalled) as info:
        supervise(commands, run, stall_seconds=1.0, max_stalls=1, log=lines.append, compile_seconds=1.0)
    assert str(info.value).startswith(f"{run} stalled 2 times, more than --max-stalls 1 (the last time: no new metrics")
    assert "killed the training process (pid " in str(info.value)
    assert str(info.value).endswith("; it has no checkpoint")
    assert len(lines) == 1 and lines[0].startswith(f"\npi_jax: {run} stalled: no new metrics for ")
    assert lines[0].endswith("; continuing from the start (it had no checkpoint yet) (stall 1 of at most 1)")
    # With no checkpoint the run started again in a clean directory (not resumed).
    assert (run / "started").read_text() == "x"


def test_after_a_stall_the_run_continues_from_its_checkpoint_and_says_so_in_its_summary(tmp_path):
    run = tmp_path / "run"
    (run / "checkpoints" / "4").mkdir(parents=True)
    lines = []
    commands = Commands(first=[*NEVER_WRITES, run], again=[*FINISHES, run], fresh=False)
    assert supervise(commands, run, stall_seconds=1.0, log=lines.append, compile_seconds=1.0) == 0
    assert "continuing from its checkpoint of update 4 (stall 1 of at most 3)" in lines[0]
    assert json.loads((run / "summary.json").read_text()) == {"status": "completed", "stalls": 1}
    assert (run / "started").read_text() == "x" and (run / "checkpoints" / "4").is_dir()


def test_a_growing_metrics_file_is_no_stall_and_the_exit_status_passes_through(tmp_path):
    grows = python(
        """
        import sys, time
        for _ in range(12):
            with open(sys.argv[1], "a") as f:
                f.write("row\\n")
            time.sleep(0.25)
        sys.exit(3)
        """,
        tmp_path / "metrics.csv",
    )
    commands = Commands(first=grows, again=FINISHES, fresh=False)
    assert supervise(commands, tmp_path, stall_seconds=1.0, log=pytest.fail) == 3
    killed = Commands(first=python("import os, signal; os.kill(os.getpid(), signal.SIGKILL)"), again=[], fresh=False)
    assert supervise(killed, tmp_path, stall_seconds=60.0) == 128 + signal.SIGKILL


def watched_child_noting_signals(received: pathlib.Path) -> list[str]:
    """A child that writes "ready", then the name of each SIGTERM or SIGINT it gets (it exits
    at SIGTERM), and asks to be stopped when its watcher dies, as train.py's does."""
    return python(
        """
        import pathlib, signal, sys, time
        from pi_jax.run.supervisor import stop_with_watcher
        received = pathlib.Path(sys.argv[1])
        def note(signum, frame):
            with open(received, "a") as f:
                f.write(signal.Signals(signum).name + "\\n")
            if signum == signal.SIGTERM:
                sys.exit(0)
        signal.signal(signal.SIGTERM, note)
        signal.signal(signal.SIGINT, note)
        stop_with_watcher()
        received.write_text("ready\\n")
        time.sleep(600)
        """,
        received,
    )


def start_watcher(child: list[str], run: pathlib.Path, received: pathlib.Path) -> subprocess.Popen:
    """`supervise` in a process of its own, watching `child`; returns once the child is ready."""
    watcher = python(
        """
        import json, pathlib, sys
        from pi_jax.run.supervisor import Commands, supervise
        child = json.loads(sys.argv[1])
        sys.exit(supervise(Commands(first=child, again=child, fresh=False), pathlib.Path(sys.argv[2]), 60.0))
        """,
        json.dumps(child),
        run,
    )
    process = subprocess.Popen(watcher, cwd=ROOT, start_new_session=True)
    deadline = time.monotonic() + 60
    while not received.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    return process


def test_stop_signals_are_passed_on_to_the_child_and_ctrl_c_is_left_to_it(tmp_path):
    """SIGTERM sent to the watcher alone reaches the child; SIGINT does not (at a terminal,
    Ctrl-C reaches the child itself, and twice would stop it at once)."""
    received = tmp_path / "received"
    process = start_watcher(watched_child_noting_signals(received), tmp_path, received)
    os.kill(process.pid, signal.SIGINT)
    time.sleep(1.0)
    assert process.poll() is None
    os.kill(process.pid, signal.SIGTERM)
    assert process.wait(timeout=60) == 0
    assert received.read_text() == "ready\nSIGTERM\n"


def test_a_stop_that_comes_before_the_child_is_started_starts_none(tmp_path):
    """SIGTERM between the watcher's handlers and its child (a sweep stopped just as it started a
    cell) is not forgotten: no child is started, and the exit status says which signal stopped it."""
    run = tmp_path / "run"
    watcher = _Watcher(stall_seconds=60.0, compile_seconds=60.0)
    with watcher.passing_signals():
        os.kill(os.getpid(), signal.SIGTERM)  # handled here, at once: there is no child yet
        assert watcher.run([*NEVER_WRITES, run], run / "metrics.csv") == 128 + signal.SIGTERM
    assert not run.exists()


def test_a_watched_process_whose_watcher_dies_is_asked_to_stop(tmp_path):
    """train.py killed outright (SIGKILL) leaves no run training unwatched: its training
    process gets SIGTERM, saves and stops."""
    received = tmp_path / "received"
    process = start_watcher(watched_child_noting_signals(received), tmp_path, received)
    os.kill(process.pid, signal.SIGKILL)
    process.wait(timeout=60)
    deadline = time.monotonic() + 30
    while received.read_text() == "ready\n" and time.monotonic() < deadline:
        time.sleep(0.05)
    assert received.read_text() == "ready\nSIGTERM\n"
