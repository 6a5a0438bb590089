"""Known, harmless dependency messages are dropped; every other line still gets through."""

import subprocess
import sys

from pi_jax.console.quiet import without_warp_probe
from pi_jax.console.stderr_filter import split_output

AOT_LINE = (
    b"E1216 07:47:06.455520    5172 cpu_aot_loader.cc:195] Loading XLA:CPU AOT result. Target machine "
    b"feature +prefer-no-gather is not  supported on the host machine. Machine type used for XLA:CPU "
    b"compilation doesn't match the machine type for execution. Compile machine features: [+64bit] vs "
    b"host machine features: [64bit]. This could lead to execution errors such as SIGILL.\n"
)


def test_only_the_lines_of_an_absent_warp_are_dropped_from_mujoco_mjx_import_output():
    printed = (
        "Failed to import warp: No module named 'warp'\n"
        "Failed to import mujoco_warp: No module named 'warp'\n"
        "Failed to import warp: CUDA driver version is insufficient\n"  # installed but broken: shown
        "something else\n"
    )
    assert without_warp_probe(printed) == "Failed to import warp: CUDA driver version is insufficient\nsomething else\n"


def test_stderr_filter_drops_the_aot_feature_lines_only():
    scatter = AOT_LINE.replace(b"prefer-no-gather", b"prefer-no-scatter")
    other_error = b"E1216 07:47:06.5 5172 cpu_compiler.cc:99] Something else went wrong.\n"
    out, held = split_output(b"", AOT_LINE + b"Traceback (most recent call last):\n" + scatter + other_error)
    assert (out, held) == (b"Traceback (most recent call last):\n" + other_error, b"")


def test_stderr_filter_holds_a_partial_log_line_and_passes_a_progress_bar_on_at_once():
    out, held = split_output(b"", b"\rtraining:  40%|####")
    assert (out, held) == (b"\rtraining:  40%|####", b"")
    out, held = split_output(b"", AOT_LINE[:100])
    assert (out, held) == (b"", AOT_LINE[:100])
    assert split_output(held, AOT_LINE[100:] + b"next") == (b"next", b"")


def test_stderr_filter_in_a_real_process_keeps_the_last_words_of_an_abort():
    code = (
        "import os\n"
        "from pi_jax.console import stderr_filter\n"
        "stderr_filter.install()\n"
        f"os.write(2, {AOT_LINE!r})\n"
        "os.write(2, b'kept before the abort\\n')\n"
        "os.abort()\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=60)
    assert proc.returncode != 0
    assert proc.stderr == b"kept before the abort\n"


def test_stderr_is_left_as_it_is_when_the_filter_process_cannot_start():
    code = (
        "import os, sys\n"
        "sys.executable = ''\n"  # as in a Python embedded in another program
        "from pi_jax.console import stderr_filter\n"
        "stderr_filter.install()\n"
        "os.write(2, b'still written\\n')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=60)
    assert proc.returncode == 0 and proc.stderr == b"still written\n"


def test_the_stderr_filter_outlives_every_signal_that_asks_a_run_to_stop():
    """SLURM sends its USR1/USR2 warning to every process of a job step, the filter included;
    the run then saves and writes on, so the filter must still be there to pass it on."""
    import time

    from pi_jax.console.terminal import StopRequests

    proc = subprocess.Popen(
        [sys.executable, "-m", "pi_jax.console.stderr_filter"], stdin=subprocess.PIPE, stdout=subprocess.PIPE
    )
    proc.stdin.write(b"before\n")
    proc.stdin.flush()
    assert proc.stdout.readline() == b"before\n"  # running, its handlers set
    for signum in StopRequests.SIGNALS:
        proc.send_signal(signum)
    time.sleep(0.2)
    out, _ = proc.communicate(b"after the signals\n", timeout=60)
    assert (proc.returncode, out) == (0, b"after the signals\n")
