"""The C++ CPU kernel of the LSTM's loops (pi_jax/models/csrc/lstm_cpu.cc) against the XLA loops it replaces."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pi_jax.models import lstm_kernel, lstm_loops

pytestmark = [
    pytest.mark.slow,  # builds the kernel with g++ and compiles programs around it
    pytest.mark.skipif(not lstm_kernel.available(), reason="no C++ compiler: the XLA loops are used"),
]


def random_problem(seeds: int, T: int, B: int, H: int, start_rate: float = 0.1):
    """Inputs of both loops, each with a leading seed axis; z_input large enough to saturate gates."""
    keys = jax.random.split(jax.random.PRNGKey(T * 1000 + B * 10 + H), 6)
    z_input = 3.0 * jax.random.normal(keys[0], (seeds, T, B, 4 * H))
    hidden_kernel = jax.random.normal(keys[1], (seeds, H, 4 * H)) / np.sqrt(H)
    carry = tuple(jax.random.normal(k, (seeds, B, H)) for k in keys[2:4])
    starts = jax.random.uniform(keys[4], (seeds, T, B)) < start_rate
    dhs = jax.random.normal(keys[5], (seeds, T, B, H))
    return z_input, hidden_kernel, carry, starts, dhs


def both_loops(forward, backward):
    """Forward, then backward with cotangents dhs (outputs) and the final carry itself; vmapped over seeds."""

    def run(z_input, hidden_kernel, carry, starts, dhs):
        last, hs, residuals = forward(z_input, hidden_kernel, carry, starts)
        return last, hs, residuals, backward(hidden_kernel, starts, dhs, last, residuals)

    return jax.jit(jax.vmap(run))


KERNEL = both_loops(lstm_kernel.recurrent_forward, lstm_kernel.recurrent_backward)
XLA = both_loops(lstm_loops.recurrent_forward, lstm_loops.recurrent_backward)


@pytest.mark.parametrize(
    "T, B, H",
    [
        (64, 1, 64),  # the learner: one 64-step sequence per minibatch, the paper's LSTM-64
        (1, 32, 64),  # acting: one step of 32 envs
        (7, 3, 20),  # sizes that are not multiples of the kernel's 16-float vectors
    ],
)
def test_the_kernel_computes_what_the_xla_loops_compute(T, B, H):
    problem = random_problem(3, T, B, H)
    assert problem[3].any() and not problem[3].all()
    kernel, xla = KERNEL(*problem), XLA(*problem)
    for got, expected in zip(jax.tree.leaves(kernel), jax.tree.leaves(xla)):
        assert got.shape == expected.shape
        np.testing.assert_allclose(got, expected, rtol=2e-5, atol=2e-6)
    assert float(jnp.abs(kernel[3][2]).max()) > 1.0  # the recurrent kernel's gradient is not trivially 0


def test_each_seed_is_computed_as_if_alone():
    """Leading dimensions are independent problems: seed 1 of three equals seed 1 run by itself."""
    problem = random_problem(3, 16, 2, 64)
    together = KERNEL(*problem)
    alone = KERNEL(*jax.tree.map(lambda x: x[1:2], problem))
    for a, b in zip(jax.tree.leaves(together), jax.tree.leaves(alone)):
        np.testing.assert_array_equal(a[1:2], b)


def test_an_episode_start_cuts_the_gradient_to_earlier_steps():
    """Where starts[t] is set, nothing before t gets a gradient from outputs at or after t."""
    z_input, hidden_kernel, carry, starts, dhs = random_problem(1, 10, 1, 64)
    starts = jnp.zeros_like(starts).at[:, 6].set(True)
    dhs = dhs.at[:, :6].set(0.0)  # only outputs from step 6 on carry a cotangent
    (_, _), _, _, ((dc_first, dh_first), dz, _, _) = KERNEL(z_input, hidden_kernel, carry, starts, dhs)
    assert float(jnp.abs(dz[:, 6:]).max()) > 0
    np.testing.assert_array_equal(dz[:, :6], 0.0)
    np.testing.assert_array_equal(dc_first, 0.0)
    np.testing.assert_array_equal(dh_first, 0.0)


def test_a_first_build_fills_an_empty_cache_with_one_library(monkeypatch, tmp_path):
    monkeypatch.setenv("PI_JAX_CACHE_DIR", str(tmp_path))
    lstm_kernel.forget()
    try:
        assert lstm_kernel.available()
        assert [path.name for path in tmp_path.iterdir()] == [f"lstm_cpu_{lstm_kernel.build_key()}.so"]
    finally:
        monkeypatch.undo()
        lstm_kernel.forget()
    first, second = lstm_kernel.available(), KERNEL(*random_problem(1, 5, 2, 16))
    assert first and all(np.isfinite(x).all() for x in jax.tree.leaves(second))
