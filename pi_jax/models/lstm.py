"""One LSTM layer over a whole sequence, with a hand-written backward pass.

The learner re-runs the LSTM over 64-step sequences hundreds of times per PPO
update, one sequence per minibatch, so its cost is that of many small
matrix-vector products in a loop. Autodiff of a scanned `nn.OptimizedLSTMCell`
accumulates the weight gradients inside the backward loop: a rank-B update of
every kernel at every step. Here the backward loop carries only (dc, dh) and
emits the pre-activation gradients; the weight gradients are then one matrix
product over all steps, and the input projection is one product before the
forward loop. The arithmetic is the cell's own (gate order i, f, g, o):

    z  = x W_x + h W_h + b          i, f, o = sigmoid(z_i, z_f, z_o), g = tanh(z_g)
    c' = f c + i g                  h' = o tanh(c')

and the weights are those of an `nn.OptimizedLSTMCell` (`cell_weights`), so a
module using this keeps the cell's parameter names and checkpoints.
`tests/test_networks.py` checks outputs and gradients against the scanned cell.
"""

from __future__ import annotations

from typing import NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp

from pi_jax.models import lstm_kernel, lstm_loops, lstm_path, taps

GATES = "ifgo"
"""Gate order of `nn.OptimizedLSTMCell`'s concatenated kernels."""


class LSTMWeights(NamedTuple):
    input_kernel: jax.Array
    """W_x [input_size, 4 * hidden]."""
    hidden_kernel: jax.Array
    """W_h [hidden, 4 * hidden]."""
    bias: jax.Array
    """b [4 * hidden]."""


def cell_weights(cell_params: dict) -> LSTMWeights:
    """The concatenated weights of an `nn.OptimizedLSTMCell`'s params (`ii`..`io`, `hi`..`ho`)."""
    return LSTMWeights(
        input_kernel=jnp.concatenate([cell_params[f"i{g}"]["kernel"] for g in GATES], -1),
        hidden_kernel=jnp.concatenate([cell_params[f"h{g}"]["kernel"] for g in GATES], -1),
        bias=jnp.concatenate([cell_params[f"h{g}"]["bias"] for g in GATES], -1),
    )


def _on_cpu_use_kernel(kernel_fn, xla_fn, hidden_size: int):
    """`kernel_fn` where the program runs on the CPU and the kernel is chosen there
    (`pi_jax.models.lstm_path`), else `xla_fn`."""
    if not lstm_path.use_kernel(hidden_size):
        return xla_fn
    return lambda *args: jax.lax.platform_dependent(*args, cpu=kernel_fn, default=xla_fn)


def _forward(weights: LSTMWeights, carry, xs: jax.Array, starts: jax.Array):
    """Returns ((c, h) after the last step, hs [T, B, H]) and what the backward pass needs."""
    input_part = xs @ weights.input_kernel + weights.bias  # [T, B, 4H], one product for all steps
    recurrent_forward = _on_cpu_use_kernel(
        lstm_kernel.recurrent_forward, lstm_loops.recurrent_forward, weights.hidden_kernel.shape[0]
    )
    carry, hs, residuals = recurrent_forward(input_part, weights.hidden_kernel, carry, starts)
    return (carry, hs), residuals


@jax.custom_vjp
def lstm_sequence(weights: LSTMWeights, carry, xs: jax.Array, starts: jax.Array):
    """An LSTM layer over a sequence, its carry zeroed wherever an episode starts.

    weights: `LSTMWeights` of an `nn.OptimizedLSTMCell`
    carry:   (c, h), each [B, H], the state before the first step
    xs:      [T, B, input_size]
    starts:  [T, B] bool, True where xs[t] is the first observation of an episode
    Returns ((c, h) after the last step, hs [T, B, H]).
    """
    return _forward(weights, carry, xs, starts)[0]


def _lstm_sequence_fwd(weights, carry, xs, starts):
    outputs, saved = _forward(weights, carry, xs, starts)
    return outputs, (weights, xs, starts, saved)


def _lstm_sequence_bwd(residuals, cotangents):
    weights, xs, starts, saved = residuals
    (dc_last, dh_last), dhs = cotangents
    recurrent_backward = _on_cpu_use_kernel(
        lstm_kernel.recurrent_backward, lstm_loops.recurrent_backward, weights.hidden_kernel.shape[0]
    )
    (dc_first, dh_first), dzs, hidden_kernel_grad, bias_grad = recurrent_backward(
        weights.hidden_kernel, starts, dhs, (dc_last, dh_last), saved
    )
    weight_grads = LSTMWeights(
        input_kernel=jnp.einsum("tbx,tbz->xz", xs, dzs),
        hidden_kernel=hidden_kernel_grad,
        bias=bias_grad,
    )
    dxs = dzs @ weights.input_kernel.T
    return weight_grads, (dc_first, dh_first), dxs, None


lstm_sequence.defvjp(_lstm_sequence_fwd, _lstm_sequence_bwd)


def fused_lstm(cell_params: dict, carry, xs: jax.Array, starts: jax.Array):
    """`lstm_sequence` with an `nn.OptimizedLSTMCell`'s params; shapes as there."""
    return lstm_sequence(cell_weights(cell_params), carry, xs, starts)


def scanned_cell_lstm(cell_params: dict, carry, xs: jax.Array, starts: jax.Array):
    """The reference: `nn.OptimizedLSTMCell` itself in a `lax.scan`, differentiated by JAX."""
    cell = nn.OptimizedLSTMCell(cell_params["hi"]["kernel"].shape[-1])

    def step(carry, inputs):
        x, start = inputs
        carry = tuple(lstm_loops.reset(part, start) for part in carry)
        return cell.apply({"params": cell_params}, carry, x)

    return jax.lax.scan(step, carry, (xs, starts))


INPUT_TAP, RECURRENT_TAP = "lstm_input", "lstm_recurrent"
"""The names under which a layer reports its two products to K-FAC (`tapped_lstm`)."""


def tapped_lstm(cell_params: dict, carry, xs: jax.Array, starts: jax.Array, layer: tuple[str, ...]):
    """The layer as K-FAC's curvature pass runs it (autodiff through a plain scan); shapes as in
    `lstm_sequence`. Both products feed the same gate pre-activations z_t = x_t W_x + h_{t-1} W_h
    + b, so both blocks take their output gradient from the input projection's tap, computed for
    all T x B steps at once; the recurrent product reports the h_{t-1} each step saw (zero at
    episode starts). Treating the steps as independent samples of one dense layer is Martens et
    al.'s (2018) simplest K-FAC for recurrent networks."""
    weights = cell_weights(cell_params)
    z_input = taps.tap((*layer, INPUT_TAP), xs, xs @ weights.input_kernel + weights.bias)
    carry, hs, residuals = lstm_loops.recurrent_forward(z_input, weights.hidden_kernel, carry, starts)
    taps.tap((*layer, RECURRENT_TAP), residuals[1])
    return carry, hs


def kfac_blocks(layers) -> list[taps.KroneckerBlock]:
    """The two Kronecker blocks of every LSTM layer among the recorded `layers`: [x, 1] (x) g for
    W_x (the `i*` kernels, joined in gate order) with the bias (the `h*` biases), and h_{t-1} (x) g
    for W_h (the `h*` kernels), g the gate pre-activation gradient."""
    blocks = []
    for layer in layers:
        if layer[-1] != INPUT_TAP:
            continue
        cell = layer[:-1]
        blocks.append(
            taps.KroneckerBlock(
                layer,
                kernels=tuple((*cell, f"i{g}", "kernel") for g in GATES),
                biases=tuple((*cell, f"h{g}", "bias") for g in GATES),
            )
        )
        blocks.append(
            taps.KroneckerBlock(
                (*cell, RECURRENT_TAP),
                kernels=tuple((*cell, f"h{g}", "kernel") for g in GATES),
                output_grads_of=layer,
            )
        )
    return blocks
