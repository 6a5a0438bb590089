"""jaxlib 0.10.0 to 0.11.0 deadlock XLA:CPU's thread pool in a batched eigh run on several CPU devices.

    python lapack_eigh_on_every_device.py batched        # hangs on jaxlib 0.10.x and 0.11.0
    python lapack_eigh_on_every_device.py one-at-a-time  # the same work, one matrix per eigh

Both finish on the locked jaxlib, which runs every batch inline (jax-ml/jax@859992407d), and
print the same number (tests/test_xla_hangs.py).

Every device (one per CPU) runs a loop of a large elementwise fusion, which XLA
splits over its intra-op thread pool, so that the loop continues on a pool thread,
and an eigh of 3 32x32 matrices. For a batch that large, jaxlib's LAPACK kernels
(`ParallelBatchMap`, jaxlib/cpu/lapack_kernels.cc) schedule the batch's chunks on
that same pool and block until they are done. Once every pool thread is blocked
so, no thread is left to run a chunk. With `lax.map` over the batch each eigh sees
one matrix, which those jaxlibs ran inline too.
"""

import os
import sys

DEVICES = max(2, len(os.sched_getaffinity(0)))
os.environ["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={DEVICES}"

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
from jax.sharding import Mesh, PartitionSpec  # noqa: E402

BATCH, SIZE, STEPS = 3, 32, 2000
"""jaxlib splits a batch when BATCH * 5 * SIZE^3 FLOP >= 2e5 and the chunks are smaller than BATCH."""


def eigh_of_each(a, one_at_a_time: bool):
    """eigh of a [BATCH, SIZE, SIZE] batch, as one call or one matrix per call."""
    return jax.lax.map(jnp.linalg.eigh, a) if one_at_a_time else jnp.linalg.eigh(a)


def on_one_device(a, one_at_a_time: bool):
    def step(_, carry):
        a, big = carry
        big = jnp.tanh(big + 0.1)
        w, v = eigh_of_each(a + 1e-6 * big[: a.size].reshape(a.shape), one_at_a_time)
        return 0.5 * (a + (v * jnp.tanh(w)[..., None, :]) @ jnp.swapaxes(v, -1, -2)), big

    return jax.lax.fori_loop(0, STEPS, step, (a, jnp.zeros(1 << 20)))[0]


def main(one_at_a_time: bool) -> None:
    mesh = Mesh(jax.devices(), ("d",))
    run = jax.jit(
        jax.shard_map(
            lambda a: on_one_device(a[0], one_at_a_time)[None],
            mesh=mesh,
            in_specs=PartitionSpec("d"),
            out_specs=PartitionSpec("d"),
        )
    )
    a = jax.random.normal(jax.random.PRNGKey(0), (DEVICES, BATCH, SIZE, SIZE))
    print("finished", float(run(a + jnp.swapaxes(a, -1, -2)).sum()), flush=True)


if __name__ == "__main__":
    main(one_at_a_time=sys.argv[1:] == ["one-at-a-time"])
