"""jaxlib 0.10.x deadlocks XLA:CPU's thread pool in batched QRs that XLA runs concurrently.

    python lapack_qr_under_concurrent_scheduling.py hang     # never finishes
    python lapack_qr_under_concurrent_scheduling.py avoided  # one seed after another: finishes

One CPU device runs 16 independent QR factorisations of 64x64 matrices, vmapped over
5 seeds: an orthogonal initialisation of 16 layers for 5 seeds at once. With XLA's
concurrency-optimised scheduler the independent QRs run at the same time on the
intra-op pool's threads, and jaxlib's LAPACK kernels (`ParallelBatchMap`) schedule each
batch's chunks on that same pool and block until they are done: once every pool
thread is blocked so, no chunk can run. `lax.map` over the seeds gives each QR one
matrix, which jaxlib runs inline.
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


def main(avoided: bool) -> None:
    keys = jax.random.split(jax.random.PRNGKey(0), SEEDS)
    init = (lambda keys: jax.lax.map(orthogonal_layers, keys)) if avoided else jax.vmap(orthogonal_layers)
    layers = jax.jit(init)(keys)
    print("finished", float(sum(layer.sum() for layer in layers)), flush=True)


if __name__ == "__main__":
    main(avoided=sys.argv[1:] == ["avoided"])
