"""Seeds split over devices: `pi_jax.setup()` gives one CPU device per core; padding is invisible."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pi_jax.run.devices import idle_devices_note, seed_devices, split_seeds


def per_seed_program(states, offset):
    """A stand-in for the training chunk: per-seed outputs that differ seed by seed."""
    x = states["x"]
    return {"x": jnp.sin(x) * 2.0 + offset}, x.sum(axis=-1)


def test_import_pi_jax_asks_for_one_cpu_device_per_core():
    import os

    cores = len(os.sched_getaffinity(0))
    assert len(jax.devices("cpu")) == cores


@pytest.mark.parametrize("num_seeds", [1, 2, 3, 5])
def test_split_seeds_computes_what_one_device_does(num_seeds):
    devices = seed_devices(num_seeds)
    if num_seeds > 1 and len(jax.devices()) < 2:
        pytest.skip("needs two devices")
    assert len(devices) == min(num_seeds, len(jax.devices()))
    states = {"x": jnp.arange(num_seeds * 4, dtype=jnp.float32).reshape(num_seeds, 4)}
    expected = per_seed_program(states, 1.0)
    outputs = split_seeds(per_seed_program, num_seeds, devices, donate=False)(states, jnp.float32(1.0))
    assert jax.tree.structure(outputs) == jax.tree.structure(expected)
    for got, want in zip(jax.tree.leaves(outputs), jax.tree.leaves(expected)):
        assert got.shape == want.shape  # the padding seed (3 and 5 seeds on 2 devices) is dropped
        np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
        assert got.sharding.device_set == set(devices)  # a full copy on every device


@pytest.mark.parametrize(
    "num_seeds, num_devices, says",
    [
        (2, 2, None),
        (4, 2, None),
        (5, 1, None),
        (1, 2, "1 seed(s) use 1 of this machine's 2 devices"),
        (3, 2, "3 seeds on 2 devices take at least as long as 4 (2 per device"),
        (5, 2, "5 seeds on 2 devices take at least as long as 6 (3 per device"),
    ],
)
def test_idle_devices_note_says_when_seeds_leave_devices_without_real_work(num_seeds, num_devices, says):
    note = idle_devices_note(num_seeds, num_devices)
    if says is None:
        assert note is None
    else:
        assert says in note
