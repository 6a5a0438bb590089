"""What two of jaxlib 0.10's deadlock workarounds cost on the installed jaxlib, which no longer
deadlocks (issue 55; the third, the scheduler flag, is benched as a whole trainer by bench.log).

    python workarounds.py [--env Hopper-v5] [--seeds 5] [--init-only] [--vmap-first]

1. The init program, its seeds one after another (`lax.map`, pi_jax.run.experiment.init_seeds)
   against vmapped (in either order: `--vmap-first`): seconds of the first call (compile and
   run) and of a later one, and whether the two give the same TrainState bit for bit.
2. ACKTR's learning (acktr preset): the seeds one after another (`lax.map`, as trained) against
   vmapped with K-FAC's eigh one matrix per call (`kfac.eigh`) and vmapped with plain batched
   `jnp.linalg.eigh`: seconds per update (the fastest of three after two untimed calls), and
   whether each gives the state of `lax.map` bit for bit.
"""

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

from pi_jax import config as config_lib
from pi_jax.bench import best_time
from pi_jax.learners.acktr import kfac
from pi_jax.learners.onpolicy.trainer import over_seeds
from pi_jax.run.devices import split_seeds
from pi_jax.run.experiment import INIT_COMPILER_OPTIONS, build_program, seed_keys


def same_bits(a, b) -> bool:
    return all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def timed_first_and_later(fn, *args):
    start = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    first = time.perf_counter() - start
    start = time.perf_counter()
    jax.block_until_ready(fn(*args))
    return out, first, time.perf_counter() - start


def init_variants(env: str, seeds: int, vmap_first: bool = False) -> None:
    config = config_lib.from_dict({"env": env, "seeds": seeds}, base=config_lib.load("paper"))
    trainer = build_program(config).trainer
    keys = seed_keys(seeds)
    variants = {
        "lax.map (as trained)": lambda k: jax.lax.map(trainer.init, k),
        "vmap": jax.vmap(trainer.init),
    }
    if vmap_first:  # the first program of a process also pays its start-up: time both orders
        variants = dict(reversed(variants.items()))
    states = {}
    for name, fn in variants.items():
        states[name], first, later = timed_first_and_later(jax.jit(fn, compiler_options=INIT_COMPILER_OPTIONS), keys)
        print(f"init, {env} pi, {seeds} seeds, {name}: first call {first:.1f} s, later {later:.2f} s", flush=True)
    print(f"init: vmap gives the lax.map state bit for bit: {same_bits(*states.values())}", flush=True)


def acktr_variants(env: str, seeds: int) -> None:
    config = config_lib.as_run(config_lib.from_dict({"env": env, "seeds": seeds}, base=config_lib.load("acktr")))
    program = build_program(config)
    trainer = program.trainer
    state = program.place(program.init(seed_keys(seeds)))
    collect = split_seeds(trainer.collect_seeds, seeds, program.devices, donate=False)
    state, data, keys, _ = jax.block_until_ready(collect(state))
    plain_eigh = jnp.linalg.eigh
    one_matrix_eigh = kfac.eigh
    variants = {
        "lax.map (as trained)": ("map", one_matrix_eigh),
        "vmap, kfac.eigh (one matrix per call)": ("vmap", one_matrix_eigh),
        "vmap, batched jnp.linalg.eigh": ("vmap", plain_eigh),
    }
    results = {}
    for name, (batching, eigh) in variants.items():
        kfac.eigh = eigh  # read by kfac._eigen at trace time
        learn = split_seeds(
            lambda inputs, b=batching: over_seeds(trainer.learn, b)(*inputs), seeds, program.devices, donate=False
        )
        seconds, _ = best_time(lambda s, learn=learn: (learn(s)[0], data, keys), (state, data, keys))
        results[name] = learn((state, data, keys))[0]
        print(f"ACKTR learning, {env} pi, {seeds} seeds, {name}: {seconds:.2f} s per update", flush=True)
    kfac.eigh = one_matrix_eigh
    reference = results.pop("lax.map (as trained)")
    for name, result in results.items():
        print(f"ACKTR: {name} gives the lax.map state bit for bit: {same_bits(reference, result)}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--init-only", action="store_true")
    parser.add_argument("--vmap-first", action="store_true", help="time the vmapped init first")
    args = parser.parse_args()
    print(f"jax {jax.__version__}, {len(jax.devices())} CPU devices", flush=True)
    init_variants(args.env, args.seeds, args.vmap_first)
    if not args.init_only:
        acktr_variants(args.env, args.seeds)


if __name__ == "__main__":
    main()
