"""The LSTM's two recurrent loops as XLA scans: what `pi_jax.models.lstm` runs off the CPU, and on
the CPU wherever the C++ kernel (`pi_jax.models.lstm_kernel`, the same arithmetic) is not the
faster (`pi_jax.models.lstm_path`). Gate order i, f, g, o, as in `nn.OptimizedLSTMCell`:

    z  = z_input + h W_h       i, f, o = sigmoid(z_i, z_f, z_o), g = tanh(z_g)
    c' = f c + i g             h' = o tanh(c')

with c and h zeroed where an episode starts.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def reset(x: jax.Array, start: jax.Array) -> jax.Array:
    """x [B, H] with the rows where `start` [B] is True set to zero."""
    return jnp.where(start[:, None], jnp.zeros_like(x), x)


def recurrent_forward(z_input: jax.Array, hidden_kernel: jax.Array, carry, starts: jax.Array):
    """The forward loop as a `lax.scan`; shapes as in `pi_jax.models.lstm_kernel.recurrent_forward`."""

    def step(carry, inputs):
        z_in, start = inputs
        c, h = (reset(x, start) for x in carry)
        z = z_in + h @ hidden_kernel
        z_i, z_f, z_g, z_o = jnp.split(z, 4, axis=-1)
        i, f, g, o = jax.nn.sigmoid(z_i), jax.nn.sigmoid(z_f), jnp.tanh(z_g), jax.nn.sigmoid(z_o)
        new_c = f * c + i * g
        tanh_c = jnp.tanh(new_c)
        new_h = o * tanh_c
        return (new_c, new_h), (new_h, (c, h, i, f, g, o, tanh_c))

    carry, (hs, residuals) = jax.lax.scan(step, carry, (z_input, starts))
    return carry, hs, residuals


def recurrent_backward(hidden_kernel: jax.Array, starts: jax.Array, dhs: jax.Array, carry_cotangent, residuals):
    """The backward loop as a `lax.scan`, then the recurrent weights' gradients as one product
    over all steps; shapes as in `pi_jax.models.lstm_kernel.recurrent_backward`."""
    hidden_kernel_t = hidden_kernel.T

    def step(carry, inputs):
        dc, dh = carry
        dh_out, start, (c_prev, _, i, f, g, o, tanh_c) = inputs
        dh = dh + dh_out
        dc = dc + dh * o * (1.0 - tanh_c * tanh_c)
        dz = jnp.concatenate(
            [dc * g * i * (1.0 - i), dc * c_prev * f * (1.0 - f), dc * i * (1.0 - g * g), dh * tanh_c * o * (1.0 - o)],
            axis=-1,
        )
        dc_prev, dh_prev = dc * f, dz @ hidden_kernel_t
        return (reset(dc_prev, start), reset(dh_prev, start)), dz

    carry_cotangent, dzs = jax.lax.scan(step, carry_cotangent, (dhs, starts, residuals), reverse=True)
    h_prev = residuals[1]  # [T, B, H], the hidden state each step saw (after resets)
    return carry_cotangent, dzs, jnp.einsum("tbh,tbz->hz", h_prev, dzs), dzs.sum(axis=(0, 1))
