"""A training process watched from outside: one that stalls is killed and its run continued.

A compiled program can hang on the CPU (docs/xla-hangs.md), and a hung process never gets to
run a Python signal handler. So `train.py` runs the training in a child process and watches
RUN_DIR/metrics.csv, which grows after every chunk (`pi_jax.run.watchdog.Watchdog`: the rule
of what a stall is). A stalled
child is killed (SIGKILL) and the run continued from its latest checkpoint with `--resume`, at
most `max_stalls` times; a run resumed from a checkpoint ends bit for bit as if it had never
stopped. Between chunks nothing is written but whole rows and orbax's atomic checkpoints, and
a resume drops the rows after its checkpoint, so a kill leaves nothing half-written behind.

Signals keep their meaning. The child is in this process's process group, so Ctrl-C at a
terminal reaches both: this process ignores SIGINT and the child saves after its current
chunk (a second Ctrl-C stops it at once), as a run without a watcher does. SIGTERM, SIGUSR1
and SIGUSR2 sent to this process are passed on to the child (when they were sent to the whole
group, the child gets them twice, which changes nothing), and a stop asked for while a
stalled child is being replaced ends the run instead. If this process dies, the child gets
SIGTERM (Linux) and saves. After Ctrl-Z and `fg`, the quiet time restarts: a paused run has
not stalled.

Jax-free: the watcher costs one `stat` of metrics.csv every POLL_SECONDS.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import functools
import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence

from pi_jax.console.stderr_filter import STOP_SIGNALS
from pi_jax.errors import UserError
from pi_jax.run.directory import read_summary, saved_updates, write_atomic
from pi_jax.run.watchdog import COMPILE_SECONDS, Stalled, Watchdog, file_size, seconds_text

STALL_MINUTES = 15.0
"""Default `--stall-min`: far above the import and compile before a run's first chunk (1-2 min)."""
MAX_STALLS = 3
"""Default `--max-stalls`: stalls continued before the run is given up."""
POLL_SECONDS = 0.5


class RunStalled(Exception):
    """A run stalled more often than it may be continued."""


@dataclasses.dataclass(frozen=True)
class Commands:
    """How to run one training run, and how to continue it."""

    first: Sequence[str]
    """The command as asked for: a new run, or one resumed."""
    again: Sequence[str]
    """Continues the run from its latest checkpoint."""
    fresh: bool
    """`first` starts the run in an empty directory: with no checkpoint yet, it may start again."""


def check_limits(stall_minutes: float, max_stalls: int) -> None:
    """UserError unless --stall-min and --max-stalls can be used."""
    if not (stall_minutes >= 0 and stall_minutes != float("inf")):
        raise UserError(f"--stall-min must be a number of minutes, 0 or more, got {stall_minutes}")
    if max_stalls < 0:
        raise UserError(f"--max-stalls must be 0 or more, got {max_stalls}")


def supervise(
    commands: Commands,
    run_dir: pathlib.Path,
    stall_seconds: float,
    max_stalls: int = MAX_STALLS,
    log: Callable[[str], None] | None = None,
    compile_seconds: float = COMPILE_SECONDS,
) -> int:
    """Runs `commands.first` to its end, continuing the run after each stall; its exit status.

    A stall past the `max_stalls`-th raises RunStalled with one line that names the run and its
    last checkpoint. A run continued after stalls records how many in summary.json (`stalls`).
    `log` says each stall (default: to stderr); `compile_seconds`: the least time allowed before
    the first chunk (`Watchdog`).
    """
    log = log or functools.partial(print, file=sys.stderr, flush=True)
    watcher = _Watcher(stall_seconds, compile_seconds)
    command, stalls = commands.first, 0
    with watcher.passing_signals():
        while True:
            try:
                code = watcher.run(command, run_dir / "metrics.csv")
            except Stalled as stall:
                stalls += 1
                saved = saved_updates(run_dir)
                if stalls > max_stalls or watcher.stop_requested or not (saved or commands.fresh):
                    why = _given_up(run_dir, stalls, max_stalls, stall, saved, watcher.stop_requested)
                    raise RunStalled(why) from None
                where = f"its checkpoint of update {saved[-1]}" if saved else "the start (it had no checkpoint yet)"
                count = f"stall {stalls} of at most {max_stalls}"
                # On a line of its own: the killed process may have left its progress bar mid-line.
                log(f"\npi_jax: {run_dir} stalled: {stall}; continuing from {where} ({count})")
                if not saved:  # a directory this command started: nothing in it to keep
                    shutil.rmtree(run_dir)
                command = commands.again if saved else commands.first
                continue
            if stalls and code == 0:
                _record_stalls(run_dir, stalls)
            return code


def _given_up(run_dir, stalls: int, max_stalls: int, stall: Stalled, saved: list[int], stopped: str | None) -> str:
    if stopped:
        why = f"stalled after {stopped} asked it to stop"
    else:
        times = "once" if stalls == 1 else f"{stalls} times"
        why = f"stalled {times}, more than --max-stalls {max_stalls}"
    where = (
        f"its last checkpoint is update {saved[-1]}: continue it with python train.py --resume {run_dir}"
        if saved
        else "it has no checkpoint"
    )
    return f"{run_dir} {why} (the last time: {stall}); {where}"


def _record_stalls(run_dir: pathlib.Path, stalls: int) -> None:
    summary = read_summary(run_dir)
    if summary is not None:
        write_atomic(run_dir / "summary.json", json.dumps({**summary, "stalls": stalls}, indent=2) + "\n")


class _Watcher:
    """Runs one child at a time, watches its metrics file, and passes stop signals on to it."""

    def __init__(self, stall_seconds: float, compile_seconds: float, poll_seconds: float = POLL_SECONDS):
        self.stall_seconds = stall_seconds
        self.compile_seconds = compile_seconds
        self.poll_seconds = poll_seconds
        self.child: subprocess.Popen | None = None
        self.watchdog: Watchdog | None = None
        self.stop_requested: str | None = None

    def run(self, command: Sequence[str], metrics: pathlib.Path) -> int:
        """Runs `command` to its end and returns its exit status (128 + N for signal N, as a
        shell says it); Stalled (the child killed) if `metrics` stops growing."""
        self.watchdog = Watchdog(
            self.stall_seconds, file_size(metrics), time.monotonic(), compile_seconds=self.compile_seconds
        )
        if self.stop_requested:  # asked to stop before there was a child to pass it on to
            return 128 + signal.Signals[self.stop_requested]
        # The child asks to be stopped when this process dies (`stop_with_watcher`) rather than
        # a preexec_fn doing it: that would fork this process, whose jax threads make a fork unsafe.
        self.child = subprocess.Popen(command, env={**os.environ, WATCHER_PID: str(os.getpid())})
        if self.stop_requested:  # asked while it was being started
            self.child.send_signal(signal.Signals[self.stop_requested])
        try:
            while (code := self.child.poll()) is None:
                time.sleep(self.poll_seconds)
                now = time.monotonic()
                self.watchdog.observe(now, file_size(metrics))
                if self.watchdog.stalled(now):
                    pid = self.child.pid
                    self.child.kill()  # a hung process never reaches a Python signal handler
                    self.child.wait()
                    raise Stalled(
                        f"no new metrics for {seconds_text(self.watchdog.quiet_for(now))} "
                        f"(limit {seconds_text(self.watchdog.limit())}); killed the training process (pid {pid})"
                    )
            return code if code >= 0 else 128 - code
        finally:
            self.child = None

    def _pass_on(self, signum, frame) -> None:
        self.stop_requested = signal.Signals(signum).name
        if self.child is not None and self.child.poll() is None:
            self.child.send_signal(signum)

    def _restart_quiet_clock(self, signum, frame) -> None:
        if self.watchdog is not None:
            self.watchdog.last_change = time.monotonic()

    def _note_interrupt(self, signum, frame) -> None:
        """Ctrl-C reached the child too (one process group): it saves, or stops at a second."""
        self.stop_requested = "SIGINT"

    @contextlib.contextmanager
    def passing_signals(self):
        """Installs the handlers while the block runs (on the main thread; elsewhere, none)."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        handlers = {sig: self._pass_on for sig in STOP_SIGNALS if sig != signal.SIGINT}
        handlers[signal.SIGINT] = self._note_interrupt
        handlers[signal.SIGCONT] = self._restart_quiet_clock
        previous = {sig: signal.signal(sig, handler) for sig, handler in handlers.items()}
        try:
            yield
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)


WATCHER_PID = "PI_JAX_WATCHER_PID"
"""Set in the training process's environment: the pid of the train.py that watches it."""


def stop_with_watcher() -> None:
    """In a watched training process: asks for SIGTERM (it saves and stops) when the watcher
    dies, so that a run is not left training unwatched (Linux's PR_SET_PDEATHSIG; elsewhere
    nothing). Called first thing by train.py's main."""
    watcher = os.environ.pop(WATCHER_PID, None)
    if watcher is None or not sys.platform.startswith("linux"):
        return
    try:
        ctypes.CDLL(None).prctl(1, int(signal.SIGTERM))  # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != int(watcher):  # it died before the request was made
        os.kill(os.getpid(), signal.SIGTERM)
