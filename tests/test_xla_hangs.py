"""The batched LAPACK programs that deadlocked jaxlib 0.10.0-0.11.0 on XLA:CPU's thread pool finish
on the locked jaxlib, with the same answer as one matrix per call (docs/xla-hangs.md).

Each reproducer in tests/reproducers/ runs in a fresh interpreter, once one matrix per LAPACK
call and then batched, three times (the deadlock was a race: one hang in three tries is a
failure). A jaxlib that brings the deadlock back fails here in minutes, not in a stalled run.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPRODUCERS = Path(__file__).parent / "reproducers"
SCRIPTS = sorted(path.name for path in REPRODUCERS.glob("*.py"))
TRIES = 3
TIMEOUT_S = 120  # each finishes in under 5 s here; the deadlock never finished at all

pytestmark = [
    pytest.mark.slow,  # subprocesses
    pytest.mark.skipif(
        len(os.sched_getaffinity(0)) < 2, reason="with one CPU jaxlib runs every batch inline: nothing can deadlock"
    ),
]


def run_reproducer(script: str, mode: str) -> str:
    """What the reproducer printed; fails the test if it ran past TIMEOUT_S or failed."""
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}  # each script sets its own
    try:
        done = subprocess.run(
            [sys.executable, str(REPRODUCERS / script), mode],
            capture_output=True,
            text=True,
            timeout=TIMEOUT_S,
            env=env,
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"{script} {mode} did not finish in {TIMEOUT_S} s: this jaxlib deadlocks again (docs/xla-hangs.md)")
    assert done.returncode == 0, f"{script} {mode} failed:\n{done.stderr[-2000:]}"
    assert done.stdout.startswith("finished"), done.stdout
    return done.stdout


@pytest.mark.parametrize("script", SCRIPTS)
def test_batched_lapack_finishes_with_the_answer_of_one_matrix_per_call(script):
    one_at_a_time = run_reproducer(script, "one-at-a-time")
    for _ in range(TRIES):
        assert run_reproducer(script, "batched") == one_at_a_time
