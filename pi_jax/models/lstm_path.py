"""Which of the LSTM's two loop implementations a CPU program runs: the C++ kernel or XLA's scans.

Which is faster depends on the CPU, the compiler and the LSTM's size, not on
what is installed: one build of the kernel ran the learner's loops 4.7 times
slower than XLA's on an AVX2 machine and faster on AVX-512 ones. So the first
program on a machine that needs an LSTM of a given size times both on that size
(a miniature of one PPO update's LSTM work: learner minibatches of one 64-step
sequence, forward and backward, and acting steps of 32 environments, 3 seeds
vmapped on every CPU device at once, as the trainer splits seeds over the
cores; the fastest of several alternating calls; about 5 s), and keeps the
answer beside the kernel's library, keyed like it (source, compiler flags,
jaxlib, CPU: `lstm_kernel.build_key`). Every later process on that machine
reads it, so one machine always runs one path (and training stays bitwise
reproducible there).

`PI_JAX_LSTM_KERNEL` overrides the timing: `kernel` (the C++ kernel wherever
it builds) or `xla`; `auto`, the default, times. Off the CPU the XLA loops
always run. `choice(hidden_size)` says which path and why; the run header and
`summary.json` report it.
"""

from __future__ import annotations

import functools
import json
import os
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pi_jax.config import ConfigError
from pi_jax.models import lstm_kernel, lstm_loops

SETTINGS = ("auto", "kernel", "xla")
KERNEL, XLA = "cpu kernel", "xla"
"""The two paths, as the run header and `summary.json` name them."""

TIMED_SEEDS, LEARNER_MINIBATCHES, ACTING_STEPS, ROUNDS = 3, 20, 4, 7
"""The timed workload: 20 learner minibatches and 4 acting steps per call (one PPO update of the
paper preset has 320 and 64 per seed), 3 seeds vmapped per CPU device, the fastest of 7 calls of
each path, the two paths alternating."""


class Choice(NamedTuple):
    path: str
    """KERNEL or XLA."""
    reason: str
    """Why, in a few words: the setting, the missing kernel, or the timing."""
    seconds: dict[str, float] | None = None
    """The timed workload's seconds per path, where it was timed."""

    def __str__(self) -> str:
        """As the run header and the bench print it: "cpu kernel (timed on this CPU: ...)"."""
        return f"{self.path} ({self.reason})"

    def record(self) -> dict[str, str]:
        """What `summary.json` and `bench.json` keep of it."""
        return {"lstm_loops": self.path, "lstm_loops_reason": self.reason}


def setting() -> str:
    """`PI_JAX_LSTM_KERNEL`, checked: one of SETTINGS."""
    value = os.environ.get("PI_JAX_LSTM_KERNEL", "auto")
    if value not in SETTINGS:
        raise ConfigError(f"PI_JAX_LSTM_KERNEL must be 'auto', 'kernel' or 'xla', not {value!r}")
    return value


def check_setting() -> None:
    """Refuses (ConfigError) a bad PI_JAX_LSTM_KERNEL, before anything compiles."""
    setting()


_LOCK = threading.Lock()


def choice(hidden_size: int) -> Choice:
    """The path CPU programs with an LSTM of `hidden_size` run (decided once per process and size)."""
    with _LOCK:  # train.py traces init and the chunk on two threads: one decides, one waits
        return _decide(setting(), hidden_size)


def use_kernel(hidden_size: int) -> bool:
    """Whether CPU programs run the C++ kernel for an LSTM of `hidden_size`."""
    return choice(hidden_size).path == KERNEL


def describe(hidden_size: int, platform: str) -> Choice:
    """The path a program on `platform` ("cpu", "gpu", ...) runs, with its reason."""
    if platform != "cpu":
        return Choice(XLA, f"XLA's loops run on {platform}")
    return choice(hidden_size)


def forget() -> None:
    """Decide again at the next `choice()`, e.g. after PI_JAX_LSTM_KERNEL changed."""
    _decide.cache_clear()
    lstm_kernel.forget()


@functools.cache
def _decide(value: str, hidden_size: int) -> Choice:
    if value == "xla":
        return Choice(XLA, "PI_JAX_LSTM_KERNEL=xla")
    if not lstm_kernel.available():  # warned there: no compiler, or the build failed
        return Choice(XLA, "the C++ kernel could not be built here")
    if value == "kernel":
        return Choice(KERNEL, "PI_JAX_LSTM_KERNEL=kernel")
    cached = _read_timings().get(str(hidden_size))
    if not (isinstance(cached, dict) and set(cached) == {KERNEL, XLA}):  # none yet, or not ours
        print(
            f"pi_jax: timing the LSTM's C++ kernel against XLA's loops on this CPU (hidden size {hidden_size}), "
            f"once per machine; the answer is kept in {_timings_file()}",
            file=sys.stderr,
            flush=True,
        )
        cached = time_both(hidden_size)
        _write_timing(hidden_size, cached)
    path = KERNEL if cached[KERNEL] <= cached[XLA] else XLA
    return Choice(path, f"timed on this CPU: kernel {cached[KERNEL]:.3f} s, XLA {cached[XLA]:.3f} s", cached)


def _timings_file() -> Path:
    return lstm_kernel.cache_dir() / f"lstm_path_{lstm_kernel.build_key()}.json"


def _read_timings() -> dict:
    try:
        timings = json.loads(_timings_file().read_text())
    except (OSError, ValueError):  # none yet, or unreadable: time again
        return {}
    return timings if isinstance(timings, dict) else {}


def _write_timing(hidden_size: int, seconds: dict[str, float]) -> None:
    """Adds one size's timing to the file, atomically (a reader never sees half a file); an
    unwritable cache only means the next process times again."""
    path = _timings_file()
    timings = {**_read_timings(), str(hidden_size): seconds}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile("w", dir=path.parent, suffix=".tmp", delete=False) as f:
            json.dump(timings, f, indent=1)
        os.replace(f.name, path)
    except OSError:
        pass


def time_both(hidden_size: int) -> dict[str, float]:
    """Seconds of the timed workload (TIMED_SEEDS, LEARNER_MINIBATCHES, ...) per path, on the CPU.

    Runs on a thread of its own: JAX's tracing state is per thread, so this may be
    called while another function traces (where `lstm.py` first asks)."""
    result: dict[str, float] = {}

    def run():
        workloads = {
            KERNEL: _workload(lstm_kernel.recurrent_forward, lstm_kernel.recurrent_backward, hidden_size),
            XLA: _workload(lstm_loops.recurrent_forward, lstm_loops.recurrent_backward, hidden_size),
        }
        for workload in workloads.values():  # compile, and run once untimed
            jax.block_until_ready(workload())
        best = {path: float("inf") for path in workloads}
        for _ in range(ROUNDS):
            for path, workload in workloads.items():
                start = time.perf_counter()
                jax.block_until_ready(workload())
                best[path] = min(best[path], time.perf_counter() - start)
        result.update(best)

    thread = threading.Thread(target=run, name="pi_jax-lstm-timing")
    thread.start()
    thread.join()
    if not result:
        raise RuntimeError("pi_jax: timing the LSTM's two paths failed (see the traceback above)")
    return result


def _workload(forward, backward, hidden_size: int):
    """A compiled miniature of one update's LSTM loops for one path, on every CPU device at once
    (each device's own TIMED_SEEDS seeds, as the trainer splits them); call it to run it once.

    Learner minibatches: forward and backward over [T=64, B=1]; acting steps: forward over
    [T=1, B=32]; each step's output feeds the next, so the steps run one after another."""
    H, S = hidden_size, TIMED_SEEDS
    mesh = jax.sharding.Mesh(np.asarray(jax.devices("cpu")), ("devices",))
    split = jax.sharding.PartitionSpec("devices")
    n = mesh.size * S
    keys = jax.random.split(jax.random.PRNGKey(0), 4)
    hidden_kernel = jax.random.normal(keys[0], (n, H, 4 * H)) / jnp.sqrt(H)
    learner_z = jax.random.normal(keys[1], (n, 64, 1, 4 * H))
    acting_z = jax.random.normal(keys[2], (n, 1, 32, 4 * H))
    learner_starts = jnp.zeros((n, 64, 1), bool).at[:, 0].set(True)
    acting_starts = jax.random.uniform(keys[3], (n, 1, 32)) < 0.01
    inputs = jax.device_put(
        (hidden_kernel, learner_z, learner_starts, acting_z, acting_starts), jax.sharding.NamedSharding(mesh, split)
    )

    def minibatch(kernel, z, starts):  # one seed: [H, 4H], [64, 1, 4H], [64, 1]
        zeros = jnp.zeros((1, H))
        last, hs, residuals = forward(z, kernel, (zeros, zeros), starts)
        _, _, d_kernel, _ = backward(kernel, starts, hs, last, residuals)
        return kernel - 1e-6 * d_kernel

    def acting_step(carry, kernel, z, starts):  # one seed: (c, h) [32, H], [H, 4H], [1, 32, 4H], [1, 32]
        return forward(z, kernel, carry, starts)[0]

    def on_one_device(kernel, learner_z, learner_starts, acting_z, acting_starts):  # [S, ...] each
        learn, act = jax.vmap(minibatch), jax.vmap(acting_step)
        kernel = jax.lax.scan(
            lambda k, _: (learn(k, learner_z, learner_starts), None), kernel, None, LEARNER_MINIBATCHES
        )[0]
        carry = (jnp.zeros((S, 32, H)), jnp.zeros((S, 32, H)))
        carry = jax.lax.scan(lambda c, _: (act(c, kernel, acting_z, acting_starts), None), carry, None, ACTING_STEPS)[0]
        return kernel, carry

    run = jax.jit(jax.shard_map(on_one_device, mesh=mesh, in_specs=split, out_specs=split, check_vma=False))
    return lambda: run(*inputs)
