"""Drops one known, harmless XLA log message from a process's stderr and passes on all else.

On the CPU, jaxlib 0.10.1 logs two lines of about 2.5 kB each time it loads a program from
jax's persistent compilation cache (which `train.py` and the tests use):

    E1216 07:47:06.455520  5172 cpu_aot_loader.cc:195] Loading XLA:CPU AOT result. Target machine
    feature +prefer-no-gather is not supported on the host machine. [...] This could lead to
    execution errors such as SIGILL.

`+prefer-no-gather` and `+prefer-no-scatter` are LLVM tuning preferences, not instruction-set
features, so this check fails on every machine (jax-ml/jax#38445); the cached program is
loaded and runs as compiled. A second run of a config would print a wall of them.

`install()` routes this process's file descriptor 2 through a small filter process
(`python -m pi_jax.console.stderr_filter`) that drops exactly those lines and copies everything else
through as it arrives. A process rather than a thread, so that whatever this one writes just
before it aborts still reaches the terminal. `PI_JAX_STDERR_FILTER=0` turns it off; where the
filter process cannot start (an embedded Python without an executable), stderr is left as it is.
"""

from __future__ import annotations

import atexit
import os
import re
import signal
import subprocess
import sys

HARMLESS = re.compile(
    rb"E\d{4} [\d:.]+ +\d+ cpu_aot_loader\.cc:\d+\] Loading XLA:CPU AOT result\. "
    rb"Target machine feature \+prefer-no-(gather|scatter) is not +supported on the host machine\.[^\n]*\n"
)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGUSR1, signal.SIGUSR2)
"""What a user or a scheduler sends a run to make it save and stop (pi_jax.console.terminal.StopRequests)."""
_LOG_LINE_START = re.compile(rb"E\d{0,4}$|E\d{4} ")
"""A partial line that may become a HARMLESS one is held until its newline."""


def split_output(pending: bytes, chunk: bytes) -> tuple[bytes, bytes]:
    """(bytes to pass on now, bytes to hold back) once `chunk` arrives after `pending`.

    Whole lines are passed on unless HARMLESS; a partial last line is passed on at once
    (a progress bar's carriage-return updates) unless it may be the start of one.
    """
    data = pending + chunk
    cut = data.rfind(b"\n") + 1
    lines, tail = re.split(rb"(?<=\n)", data[:cut]), data[cut:]
    out = b"".join(line for line in lines if not HARMLESS.fullmatch(line))
    if _LOG_LINE_START.match(tail):
        return out, tail
    return out + tail, b""


def _write_all(fd: int, data: bytes) -> None:
    while data:
        data = data[os.write(fd, data) :]


def main() -> None:
    """The filter process: stdin (the parent's fd 2) to stdout (the parent's original stderr)."""
    # It ends when the parent's end of the pipe closes, not on a signal sent to the whole
    # process group or job step (Ctrl-C; a scheduler's SIGTERM; SLURM's USR1/USR2 warning of a
    # time limit, whose default action would kill it), so that it outlives the parent's last
    # words: the parent goes on to save a checkpoint and writes to this pipe as it does.
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    pending = b""
    try:
        while chunk := os.read(0, 1 << 16):
            out, pending = split_output(pending, chunk)
            _write_all(1, out)
        _write_all(1, pending)
    except BrokenPipeError:  # the terminal went away
        pass


_installed = False


def install() -> None:
    """Routes this process's fd 2 through the filter process, once per process."""
    global _installed
    if _installed or os.environ.get("PI_JAX_STDERR_FILTER", "1") == "0":
        return
    _installed = True
    sys.stderr.flush()
    try:
        original = os.dup(2)
    except OSError:  # no stderr to filter
        return
    try:
        if not sys.executable:
            raise OSError("no Python executable to run the filter with")
        child = subprocess.Popen(
            [sys.executable, "-m", "pi_jax.console.stderr_filter"], stdin=subprocess.PIPE, stdout=original
        )
    except OSError:  # the filter cannot start: stderr stays as it is, those two lines included
        os.close(original)
        return
    os.dup2(child.stdin.fileno(), 2)
    pipe = os.fstat(2)
    child.stdin.close()  # fd 2 is now the pipe's only write end here
    atexit.register(_uninstall, child, original, (pipe.st_dev, pipe.st_ino))


def _uninstall(child: subprocess.Popen, original: int, pipe: tuple[int, int]) -> None:
    """At exit: fd 2 back to the original stderr, and the filter drained before the prompt returns."""
    sys.stderr.flush()
    current = os.fstat(2)
    if (current.st_dev, current.st_ino) == pipe:  # not replaced since (pytest's capture does)
        os.dup2(original, 2)
    os.close(original)
    try:
        child.wait(timeout=5)  # may wait longer on a subprocess that inherited fd 2
    except subprocess.TimeoutExpired:
        pass


if __name__ == "__main__":
    main()
