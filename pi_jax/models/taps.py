"""The taps through which a network shows K-FAC its dense products, and the blocks they form.

A learner that needs each layer's inputs and output gradients (ACKTR's K-FAC,
pi_jax.learners.acktr.kfac) runs the network inside `recording`: every `nn.Dense` call is
recorded, and a module with weights of its own (the LSTM) reports its products with `tap` and
names its blocks with `KroneckerBlock`. Outside `recording` a tap returns its output unchanged and
costs nothing. This module belongs to the models (it imports only flax and jax), so that a model
never imports a learner.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
from collections.abc import Iterator, Mapping

import flax.linen as nn
import jax

Path = tuple[str, ...]
"""A position in a parameter tree: the keys from its root."""


# ---------------------------------------------------------------------------- taps
class Recording:
    """What one `recording` block saw: every tapped layer's input, by `prefix` + layer path."""

    def __init__(self, prefix: Path, perturbations: Mapping[Path, jax.Array] | None):
        self.prefix = prefix
        self.inputs: dict[Path, jax.Array] = {}
        self.perturbations = perturbations or {}

    def __call__(self, layer: Path, inputs: jax.Array, output: jax.Array | None) -> jax.Array | None:
        layer = (*self.prefix, *layer)
        if layer in self.inputs:
            raise ValueError(f"layer {'/'.join(layer)} was applied twice; its K-FAC block needs one application")
        self.inputs[layer] = inputs
        return output + self.perturbations[layer] if layer in self.perturbations else output


_ACTIVE: contextvars.ContextVar[Recording | None] = contextvars.ContextVar("kfac_recording", default=None)


def recording_active() -> bool:
    """True inside `recording`: modules with their own taps then take their tapped path."""
    return _ACTIVE.get() is not None


def tap(layer: Path, inputs: jax.Array, output: jax.Array | None = None) -> jax.Array | None:
    """Reports a dense product `output = inputs @ W (+ b)` to the active recording (if any),
    which records `inputs` [..., in] and may add a perturbation to `output` [..., out] (None:
    the product's output gradient is another tap's, see `KroneckerBlock.output_grads_of`)."""
    active = _ACTIVE.get()
    return output if active is None else active(layer, inputs, output)


@contextlib.contextmanager
def recording(prefix: Path = (), perturbations: Mapping[Path, jax.Array] | None = None) -> Iterator[Recording]:
    """Within the block, every `nn.Dense.__call__` (and every `tap`) is recorded under
    `prefix + the module's path` (the path of its parameters in `prefix`'s subtree)."""
    record = Recording(prefix, perturbations)

    def intercept(next_fun, args, kwargs, context):
        output = next_fun(*args, **kwargs)
        if isinstance(context.module, nn.Dense) and context.method_name == "__call__":
            return record(context.module.path, args[0], output)
        return output

    token = _ACTIVE.set(record)
    try:
        with nn.intercept_methods(intercept):
            yield record
    finally:
        _ACTIVE.reset(token)


@dataclasses.dataclass(frozen=True)
class KroneckerBlock:
    """One A (x) G block: `kernels` [in, out_i] joined along the output axis, `biases` [out_i]
    as one more input row; its statistics are those recorded at `layer` (inputs) and
    `output_grads_of` (the layer whose output gradient it shares; itself unless stated)."""

    layer: Path
    kernels: tuple[Path, ...]
    biases: tuple[Path, ...] = ()
    output_grads_of: Path | None = None

    @property
    def grads_layer(self) -> Path:
        return self.output_grads_of or self.layer
