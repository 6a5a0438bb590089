"""Seeds over devices: every core of a CPU (or every GPU) trains its share of the seeds.

XLA runs this kind of work (small, sequential loops) on one core per device,
so a 2-core machine would leave a core idle. `pi_jax.setup()` (which every command
calls first) asks XLA for one CPU device per core (`--xla_force_host_platform_device_count`,
unless XLA_FLAGS already sets it), and `split_seeds` splits the seeds over the devices, so all
cores are busy in ONE compiled, SPMD-partitioned program. Seeds never
interact, so each computes what it would alone (`tests/test_trainer.py`
compares); when the seeds do not divide evenly, the last seed is duplicated to
fill the last device and the copy is thrown away.

The arrays a split program takes and returns are replicated on all its devices,
so the driver, checkpoints and evaluation never see the split.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

SEED_AXIS = "seeds"


def seed_devices(num_seeds: int) -> list:
    """The devices `num_seeds` seeds train on: all local devices, but no more than seeds."""
    return jax.local_devices()[: max(1, num_seeds)]


def seeds_per_device(num_seeds: int, num_devices: int) -> int:
    """How many seeds each device trains: ceil(S / D), the last device's padded with copies."""
    return -(-num_seeds // num_devices)


def idle_devices_note(num_seeds: int, num_devices: int) -> str | None:
    """A note when `num_seeds` leave some of the machine's `num_devices` devices without real
    seeds to train, else None.

    Each device trains ceil(S / D) seeds (acting one after another), so 3 seeds on 2 devices
    take at least as long as 4, the fourth a discarded copy of the last, and 1 seed leaves all
    but one device idle. A cell trained in parts fills the machine with parts of D seeds.
    """
    if num_seeds < num_devices:
        return f"pi_jax: {num_seeds} seed(s) use {num_seeds} of this machine's {num_devices} devices"
    per_device = seeds_per_device(num_seeds, num_devices)
    padded = per_device * num_devices
    if num_seeds == padded:
        return None
    return (
        f"pi_jax: {num_seeds} seeds on {num_devices} devices take at least as long as {padded} "
        f"({per_device} per device, the padding a discarded copy of the last seed); "
        f"a multiple of {num_devices} seeds keeps every device on real seeds"
    )


def _seed_mesh(devices: list) -> Mesh:
    return Mesh(np.asarray(devices), (SEED_AXIS,))


def replicated(devices: list) -> NamedSharding:
    """The sharding of what `split_seeds` programs take and return: a full copy on each device."""
    return NamedSharding(_seed_mesh(devices), PartitionSpec())


def split_seeds(fn: Callable, num_seeds: int, devices: list, donate: bool = True) -> Callable:
    """jit of `fn(states [S], *args) -> outputs [S, ...]` with the S seeds split over `devices`.

    Every leaf of `states` and of the outputs has the seed axis first; `args`
    are the same for all seeds. Each device runs `fn` on ceil(S / D) seeds;
    inputs and outputs are replicated on all devices.

    Each device takes its rows of the replicated input and all-gathers the
    outputs inside the `shard_map`: padding and slicing outside it would make
    the partitioner emit thousands of small fusions for the trainer's ~300
    state leaves, and compile much longer (docs/performance.md).
    """
    per_device = seeds_per_device(num_seeds, len(devices))

    def own_seeds(states, args):
        first = jax.lax.axis_index(SEED_AXIS) * per_device
        rows = jnp.minimum(first + jnp.arange(per_device), num_seeds - 1)  # padding repeats the last seed
        outputs = fn(jax.tree.map(lambda x: jnp.take(x, rows, axis=0), states), *args)
        return jax.tree.map(lambda x: jax.lax.all_gather(x, SEED_AXIS, tiled=True)[:num_seeds], outputs)

    mesh = _seed_mesh(devices)
    run = jax.shard_map(
        own_seeds,
        mesh=mesh,
        in_specs=PartitionSpec(),
        out_specs=PartitionSpec(),
        check_vma=False,  # MJX's solver has loops whose carry types vary across devices
    )
    sharding = NamedSharding(mesh, PartitionSpec())
    return jax.jit(
        lambda states, *args: run(states, args),
        in_shardings=sharding,
        out_shardings=sharding,
        donate_argnums=0 if donate else (),
    )
