"""The trainer under `rollout_batching: map` beside `vmap`, on one machine, in one run:

    python docs/results/bench-2026-12-18-layout/layout_ab.py Hopper-v5 [Walker2d-v5 ...]

Each task's two training programs (paper preset, pi, 5 seeds x 32 envs, 2 updates per call) are
compiled first, while anything else may run; then every other pi_jax process on the machine (a
campaign) is paused with SIGSTOP, each program is timed twice, alternating, as the fastest of 3
calls after 2 (`pi_jax.bench.best_time`), and the paused processes are continued. Last, the
parameters both layouts reach from the same initial state are compared.
"""

import contextlib
import os
import signal
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from pi_jax.bench import best_time
from pi_jax.config import as_run, load
from pi_jax.run.experiment import build_program, seed_keys

UPDATES = 2
SEEDS = 5
LAYOUTS = ("map", "vmap")


@contextlib.contextmanager
def others_paused():
    """Every other pi_jax process on the machine (a campaign's sweep and its training process)
    stopped with SIGSTOP inside the block, continued with SIGCONT after it."""
    listed = subprocess.run(["pgrep", "-f", "pi_jax|submitit"], capture_output=True, text=True).stdout
    paused = [int(pid) for pid in listed.split() if int(pid) != os.getpid()]
    print(f"pausing {len(paused)} processes", flush=True)
    for pid in paused:
        os.kill(pid, signal.SIGSTOP)
    try:
        yield
    finally:
        for pid in paused:
            os.kill(pid, signal.SIGCONT)
        print("continued", flush=True)


def fresh_state(program):
    """The initial state of seeds 1..SEEDS, placed on the program's devices (every call the same)."""
    return program.place(program.init(seed_keys(SEEDS)))


def compiled(env: str, layout: str):
    config = as_run(load("paper").replace(env=env, policy="pi", seeds=SEEDS, updates_per_chunk=UPDATES))
    config = config.replace(rollout_batching=layout)
    program = build_program(config)
    start = time.perf_counter()
    chunk = program.chunk.lower(fresh_state(program), jnp.int32(UPDATES)).compile()
    print(f"{env} {layout}: compiled in {time.perf_counter() - start:.0f} s", flush=True)
    return config, program, chunk


def main(envs: list[str]) -> None:
    programs = {(env, layout): compiled(env, layout) for env in envs for layout in LAYOUTS}
    with others_paused():
        time.sleep(2)
        for _ in range(2):
            for (env, layout), (config, program, chunk) in programs.items():
                call = lambda state, n, chunk=chunk: chunk(state, n)[0]  # noqa: E731
                seconds, _ = best_time(call, fresh_state(program), jnp.int32(UPDATES))
                rate = UPDATES * config.steps_per_update * config.seeds / seconds
                print(f"{env} {layout}: {rate:,.0f} env steps/s ({seconds / UPDATES:.2f} s/update)", flush=True)
    for env in envs:
        params = [
            jax.tree.leaves(jax.device_get(chunk(fresh_state(program), jnp.int32(UPDATES))[0].params))
            for _, program, chunk in (programs[(env, layout)] for layout in LAYOUTS)
        ]
        equal = all(np.array_equal(a, b) for a, b in zip(*params))
        largest = max(float(np.max(np.abs(a - b))) for a, b in zip(*params))
        print(f"{env}: parameters after {UPDATES} updates bitwise equal: {equal}, largest difference {largest:.1e}")


if __name__ == "__main__":
    main(sys.argv[1:])
