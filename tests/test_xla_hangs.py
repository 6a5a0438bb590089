"""The deadlock of jaxlib's batched LAPACK kernels on XLA:CPU's thread pool still happens on the
locked jaxlib (docs/xla-hangs.md), and the way pi_jax avoids it still avoids it.

Each reproducer in tests/reproducers/ is run twice in a fresh interpreter: as pi_jax runs
such work (`avoided`, one matrix per LAPACK call), which must finish, and as the batched
program that hangs, which must not finish in five times the first run's time, in one of three
tries (it is a race). When a jaxlib upgrade fixes the deadlock, that fails and says what can go.
"""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPRODUCERS = Path(__file__).parent / "reproducers"
TRIES = 3
WORKAROUNDS = {
    "lapack_eigh_on_every_device.py": "K-FAC's eigh runs one matrix per call (pi_jax/learners/acktr/kfac.py)",
    "lapack_qr_under_concurrent_scheduling.py": "the init program runs the seeds one after another "
    "(pi_jax/run/experiment.py)",
}

pytestmark = [
    pytest.mark.slow,  # subprocesses, and a wait of at least 30 s each
    pytest.mark.skipif(
        len(os.sched_getaffinity(0)) < 2, reason="with one CPU jaxlib runs every batch inline: nothing can deadlock"
    ),
]


def run_reproducer(script: str, mode: str, timeout: float) -> tuple[subprocess.CompletedProcess | None, float]:
    """(the finished process, or None if it ran past `timeout`; its seconds)."""
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}  # each script sets its own
    start = time.monotonic()
    try:
        done = subprocess.run(
            [sys.executable, str(REPRODUCERS / script), mode], capture_output=True, text=True, timeout=timeout, env=env
        )
    except subprocess.TimeoutExpired:
        return None, time.monotonic() - start
    return done, time.monotonic() - start


@pytest.mark.parametrize("script", sorted(WORKAROUNDS))
def test_batched_lapack_still_deadlocks_and_one_matrix_per_call_does_not(script):
    avoided, seconds = run_reproducer(script, "avoided", timeout=300)
    assert avoided is not None and avoided.returncode == 0, f"{script} avoided did not finish: {avoided}"
    assert avoided.stdout.startswith("finished")

    patience = max(30.0, 5 * seconds)  # compile and run of the avoided program, five times over
    finished = []
    for _ in range(TRIES):  # a deadlock is a race: one try that hangs is enough
        hung, _ = run_reproducer(script, "hang", timeout=patience)
        if hung is None:
            return
        finished.append(hung.returncode)
    pytest.fail(
        f"{script} hang finished {TRIES} times in under {patience:.0f} s (exit statuses {finished}): this jaxlib "
        f"no longer deadlocks on batched LAPACK calls. The workaround can go: {WORKAROUNDS[script]}; update "
        "docs/xla-hangs.md and delete this reproducer."
    )
