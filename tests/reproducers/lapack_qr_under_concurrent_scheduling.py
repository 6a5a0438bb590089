"""jaxlib 0.10.0 to 0.11.0 deadlock XLA:CPU's thread pool in batched QRs that XLA runs concurrently.

    python lapack_qr_under_concurrent_scheduling.py batched        # hangs on jaxlib 0.10.x and 0.11.0
    python lapack_qr_under_concurrent_scheduling.py one-at-a-time  # one seed after another

Both finish on the locked jaxlib, which runs every batch inline (jax-ml/jax@859992407d), and
print the same number (tests/test_xla_hangs.py).

One CPU device runs 16 independent QR factorisations of 64x64 matrices, vmapped over
5 seeds: an orthogonal initialisation of 16 layers for 5 seeds at once. With XLA's
concurrency-optimised scheduler the independent QRs run at the same time on the
intra-op pool's threads, and jaxlib's LAPACK kernels (`ParallelBatchMap`) schedule each
batch's chunks on that same pool and block until they are done: once every pool
thread is blocked so, no chunk can run. `lax.map` over the seeds gives each QR one
matrix, which those jaxlibs ran inline too.
"""

import os
import sys

os.environ["XLA_FLAGS"] = "--xla_cpu_enable_concurrency_optimized_scheduler=true"

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

SEEDS, LAYERS, SIZE = 5, 16, 64


def orthogonal_layers(key):
    """LAYERS orthogonal [SIZE, SIZE] matrices from one key."""
    keys = jax.random.split(key, LAYERS)
    return [jnp.linalg.qr(jax.random.normal(k, (SIZE, SIZE)))[0] for k in keys]


def main(one_at_a_time: bool) -> None:
    keys = jax.random.split(jax.random.PRNGKey(0), SEEDS)
    init = (lambda keys: jax.lax.map(orthogonal_layers, keys)) if one_at_a_time else jax.vmap(orthogonal_layers)
    layers = jax.jit(init)(keys)
    print("finished", float(sum(layer.sum() for layer in layers)), flush=True)


if __name__ == "__main__":
    main(one_at_a_time=sys.argv[1:] == ["one-at-a-time"])
