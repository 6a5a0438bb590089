"""K-FAC (Martens and Grosse 2015) for flax networks of dense layers, as an optax transformation.

ACKTR (Wu et al. 2017) steps along the natural gradient F^-1 g, with the Fisher F of the policy
(and the value function's Gauss-Newton matrix) approximated block by block: for a dense layer
s = a W + b, over M samples,

    F_layer ~ A (x) G,   A = E[a a^T] (a with a 1 appended for the bias),   G = E[g g^T]

where g = d(-log p)/ds is the gradient of one sample's negative log-likelihood at the layer's
output. Then F_layer^-1 vec(dW) = vec(A^-1 dW G^-1). The two factors are running averages, their
eigendecompositions refreshed every few updates; the damped inverse is applied in their
eigenbases, (A (x) G + damping I)^-1 exactly.

How the statistics are taken (`pi_jax.models.taps.recording`): every `nn.Dense` call inside the
`with` block has its input recorded and a perturbation added to its output (zero, so the value is unchanged), so
that the gradient of the Fisher loss with respect to the perturbations is g for every layer at
once. Any flax network built of `nn.Dense` layers is served by this; a module with weights of its
own (the LSTM, `pi_jax.models.networks.LSTMStack`) reports its layers through `taps.tap`.

Which parameter gets which block is `blocks(params, recorded)`: each recorded layer a Kronecker
block (its kernels concatenated along the output axis, and its biases as an input row); leaves
named in `exact_diagonals` their exact Fisher diagonal (the log-std of a Gaussian: 2 per
dimension); any other leaf the plain gradient (and `blocks` says which those are).

The optimiser (`kfac`) follows OpenAI Baselines' `KfacOptimizer`: precondition, then scale the
step so that its predicted KL, lr^2 * sum(g . F^-1 g), stays under `kl_clip` (the trust region),
then momentum: `m = momentum * m + step`, update `-lr * m`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Collection, Mapping, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax

from pi_jax.models.taps import KroneckerBlock, Path


# --------------------------------------------------------------------------- blocks
def dense_block(params: Mapping, layer: Path) -> KroneckerBlock:
    """The block of an `nn.Dense` at `layer`: its kernel, and its bias if it has one."""
    node = _get(params, layer)
    return KroneckerBlock(layer, ((*layer, "kernel"),), ((*layer, "bias"),) if "bias" in node else ())


def _get(tree: Mapping, path: Path) -> Any:
    for key in path:
        tree = tree[key]
    return tree


def _leaf_paths(tree: Any, prefix: Path = ()) -> list[Path]:
    if isinstance(tree, Mapping):
        return [p for key, value in tree.items() for p in _leaf_paths(value, (*prefix, key))]
    return [prefix]


@dataclasses.dataclass(frozen=True)
class Blocks:
    """Which block each parameter leaf gets."""

    kronecker: tuple[KroneckerBlock, ...]
    exact_diagonals: Mapping[Path, float]
    """Leaf -> its exact Fisher diagonal (per element, the same for all)."""
    plain: tuple[Path, ...]
    """Leaves in no block: they take the plain gradient."""

    def of(self) -> dict[Path, str]:
        """{leaf path: "kronecker" | "diagonal" | "plain"}."""
        kinds = {leaf: "kronecker" for block in self.kronecker for leaf in (*block.kernels, *block.biases)}
        return kinds | {leaf: "diagonal" for leaf in self.exact_diagonals} | {leaf: "plain" for leaf in self.plain}


def blocks(
    params: Mapping,
    layers: Sequence[Path],
    special: Sequence[KroneckerBlock] = (),
    exact_diagonals: Mapping[Path, float] | None = None,
) -> Blocks:
    """A dense block for every recorded layer not in `special`, the `special` blocks as given
    (layers whose weights are not an `nn.Dense`'s, such as the LSTM's), the exact diagonals, and
    every other leaf plain. A leaf in two blocks is an error."""
    exact_diagonals = dict(exact_diagonals or {})
    special_layers = {b.layer for b in special}
    kronecker = tuple(dense_block(params, layer) for layer in layers if layer not in special_layers) + tuple(special)
    owners: dict[Path, Path] = {}
    for block in kronecker:
        for leaf in (*block.kernels, *block.biases):
            if leaf in owners or leaf in exact_diagonals:
                raise ValueError(f"parameter {'/'.join(leaf)} is in two K-FAC blocks")
            owners[leaf] = block.layer
    plain = tuple(p for p in _leaf_paths(params) if p not in owners and p not in exact_diagonals)
    return Blocks(kronecker, exact_diagonals, plain)


def restricted(plan: Blocks, roots: Collection[str]) -> Blocks:
    """The part of `plan` for the leaves under the top-level keys `roots`: the plan of an
    optimiser of that subtree alone (`{key: params[key] for key in roots}`)."""
    inside = lambda path: path[0] in roots  # noqa: E731
    return Blocks(
        tuple(block for block in plan.kronecker if inside(block.layer)),
        {leaf: value for leaf, value in plan.exact_diagonals.items() if inside(leaf)},
        tuple(leaf for leaf in plan.plain if inside(leaf)),
    )


# ----------------------------------------------------------------------- statistics
class Factors(NamedTuple):
    inputs: jax.Array
    """A [in (+1), in (+1)]: E[a a^T], a 1 appended to a when the block has biases."""
    output_grads: jax.Array
    """G [out, out]: E[g g^T] of one sample's output gradient."""


def _rows(x: jax.Array) -> jax.Array:
    return x.reshape(-1, x.shape[-1])


def layer_factors(inputs: jax.Array, output_grads: jax.Array, with_bias: bool) -> Factors:
    """A and G of one layer from its inputs [..., in] and the Fisher loss's gradient at its
    output [..., out], that loss being the MEAN over the M samples (so one sample's gradient is
    M times the recorded one)."""
    a, g = _rows(inputs), _rows(output_grads)
    m = a.shape[0]
    if with_bias:
        a = jnp.concatenate([a, jnp.ones((m, 1), a.dtype)], axis=1)
    g = g * m
    return Factors(a.T @ a / m, g.T @ g / m)


def zero_perturbations(plan: Blocks, params: Mapping, inputs: Mapping[Path, Any]) -> dict[Path, jax.Array]:
    """{layer: zeros [..., out]} for every block with an output of its own; `inputs`: the
    recorded inputs (or their shapes, from `jax.eval_shape`)."""
    return {
        block.layer: jnp.zeros((*inputs[block.layer].shape[:-1], _block_matrix(params, block).shape[-1]))
        for block in plan.kronecker
        if block.output_grads_of is None
    }


def fisher_factors(
    fisher_loss: Callable[[Mapping[Path, jax.Array]], tuple[jax.Array, dict]],
    perturbations: Mapping[Path, jax.Array],
    plan: Blocks,
) -> dict[Path, Factors]:
    """{block layer: Factors} of one batch. `fisher_loss(perturbations)` must run the networks
    inside `recording(..., perturbations)` and return (the mean over samples of -log p of targets
    drawn from the model itself, the recording's inputs); `perturbations` from `zero_perturbations`."""
    grads, inputs = jax.grad(fisher_loss, has_aux=True)(dict(perturbations))
    return {
        block.layer: layer_factors(
            jax.lax.stop_gradient(inputs[block.layer]), grads[block.grads_layer], bool(block.biases)
        )
        for block in plan.kronecker
    }


# ------------------------------------------------------------------------ optimiser
class Eigen(NamedTuple):
    input_values: jax.Array
    input_vectors: jax.Array
    grad_values: jax.Array
    grad_vectors: jax.Array


class KFACState(NamedTuple):
    count: jax.Array
    """int32 updates done."""
    factors: tuple
    """Factors per block (in the plan's order), running averages."""
    eigen: tuple
    """Eigen per block, of the factors at the last refresh."""
    momentum: Any
    """Like the parameters: the velocity."""
    trust_scale: jax.Array
    """The last step's trust-region scale (1: inside the region)."""


@jax.custom_batching.custom_vmap
def eigh(matrix: jax.Array) -> tuple[jax.Array, jax.Array]:
    """`jnp.linalg.eigh` of one symmetric [n, n] matrix that stays one matrix per LAPACK call under
    `vmap` (its batches run one after another, `lax.map`).

    Batched, such a call deadlocked jaxlib 0.10.0-0.11.0 on XLA's thread pool (docs/xla-hangs.md).
    The locked jaxlib runs batches inline and finishes, but one matrix per call is still no
    slower: ACKTR's learning vmapped over 5 hopper seeds takes 0.16 s per update with it and 0.18 s
    with batched calls (docs/performance.md). The eigenpairs are the same bit for bit.
    """
    values, vectors = jnp.linalg.eigh(matrix)
    return values, vectors


@eigh.def_vmap
def _eigh_each(axis_size: int, in_batched: list[bool], matrix: jax.Array):
    del axis_size
    if not in_batched[0]:
        return eigh(matrix), (False, False)
    return jax.lax.map(eigh, matrix), (True, True)


def _eigen(factors: Factors) -> Eigen:
    input_values, input_vectors = eigh(factors.inputs)
    grad_values, grad_vectors = eigh(factors.output_grads)
    # a covariance is positive semi-definite; round-off can make its smallest eigenvalues negative
    return Eigen(jnp.maximum(input_values, 0.0), input_vectors, jnp.maximum(grad_values, 0.0), grad_vectors)


def precondition(eigen: Eigen, grad: jax.Array, damping: float) -> jax.Array:
    """(A (x) G + damping I)^-1 applied to `grad` [in (+1), out], in the factors' eigenbases."""
    rotated = eigen.input_vectors.T @ grad @ eigen.grad_vectors
    scaled = rotated / (eigen.input_values[:, None] * eigen.grad_values[None, :] + damping)
    return eigen.input_vectors @ scaled @ eigen.grad_vectors.T


def _set(tree: dict, path: Path, value) -> dict:
    if len(path) == 1:
        return {**tree, path[0]: value}
    return {**tree, path[0]: _set(tree[path[0]], path[1:], value)}


def _block_matrix(tree: Mapping, block: KroneckerBlock) -> jax.Array:
    """The block's weights as one matrix [in (+1), out]: kernels side by side, biases below."""
    kernel = jnp.concatenate([_get(tree, p) for p in block.kernels], axis=-1)
    if not block.biases:
        return kernel
    return jnp.concatenate([kernel, jnp.concatenate([_get(tree, p) for p in block.biases])[None]], axis=0)


def _unblock(tree: dict, block: KroneckerBlock, matrix: jax.Array) -> dict:
    widths = [_get(tree, p).shape[-1] for p in block.kernels]
    splits = [sum(widths[: i + 1]) for i in range(len(widths) - 1)]
    kernel_rows = matrix[:-1] if block.biases else matrix
    for path, part in zip(block.kernels, jnp.split(kernel_rows, splits, axis=-1)):
        tree = _set(tree, path, part)
    for path, part in zip(block.biases, jnp.split(matrix[-1], splits)):
        tree = _set(tree, path, part)
    return tree


def natural_gradient(plan: Blocks, eigen: Sequence[Eigen], grads: dict, damping: float) -> dict:
    """Every block's part of `grads` preconditioned; the plain leaves as they are."""
    out = grads
    for index, block in enumerate(plan.kronecker):
        out = _unblock(out, block, precondition(eigen[index], _block_matrix(grads, block), damping))
    for path, diagonal in plan.exact_diagonals.items():
        out = _set(out, path, _get(grads, path) / (diagonal + damping))
    return out


def trust_region_scale(grads, step, learning_rate, kl_clip: float) -> jax.Array:
    """min(1, sqrt(kl_clip / (lr^2 g . step))): Baselines' bound on the step's predicted KL."""
    predicted_kl = learning_rate**2 * sum(jnp.vdot(g, s) for g, s in zip(jax.tree.leaves(grads), jax.tree.leaves(step)))
    return jnp.minimum(1.0, jnp.sqrt(kl_clip / jnp.maximum(predicted_kl, 1e-30)))


STEP_SIZE_RANGE = (1e-8, 1.0)
"""Where the KL-adaptive step size stays (acktr_cont.py's min_stepsize, max_stepsize)."""


def adapted_step_size(step_size: jax.Array, kl: jax.Array, desired_kl: float) -> jax.Array:
    """Baselines' original continuous-control ACKTR (acktr_cont.py): after an update whose KL
    exceeds twice `desired_kl` the step size is divided by 1.5, after one below half it is
    multiplied by 1.5, else kept; always within STEP_SIZE_RANGE."""
    low, high = STEP_SIZE_RANGE
    smaller = jnp.maximum(step_size / 1.5, low)
    larger = jnp.minimum(step_size * 1.5, high)
    return jnp.where(kl > 2 * desired_kl, smaller, jnp.where(kl < desired_kl / 2, larger, step_size))


class AdaptiveStepState(NamedTuple):
    kfac: KFACState
    step_size: jax.Array
    """The step size of the next update (the learner adapts it: `adapted_step_size`)."""


def kl_adaptive(inner: optax.GradientTransformationExtraArgs, initial_step_size: float):
    """`inner` (a `kfac`) stepping with a step size held in the state instead of its own
    learning rate; the learner sets the next one from the update's KL (`adapted_step_size`)."""

    def init(params) -> AdaptiveStepState:
        return AdaptiveStepState(inner.init(params), jnp.float32(initial_step_size))

    def update(grads, state: AdaptiveStepState, params=None, **extra):
        updates, kfac_state = inner.update(grads, state.kfac, params, learning_rate=state.step_size, **extra)
        return updates, AdaptiveStepState(kfac_state, state.step_size)

    return optax.GradientTransformationExtraArgs(init, update)


def kfac(
    plan: Blocks,
    learning_rate: float | optax.Schedule,
    momentum: float = 0.9,
    kl_clip: float = 0.001,
    damping: float = 0.01,
    stats_decay: float = 0.99,
    inverse_every: int = 1,
) -> optax.GradientTransformationExtraArgs:
    """K-FAC with Baselines' trust region and momentum. `update(grads, state, params,
    factors=...)` takes this batch's `fisher_factors` and returns the parameter update;
    `learning_rate=` there overrides the schedule (`kl_adaptive`).

    The running factors start at the first batch's (no zero-initialised bias) and then decay by
    `stats_decay` per update; their eigendecompositions are refreshed when the update count is a
    multiple of `inverse_every`."""
    schedule = learning_rate if callable(learning_rate) else (lambda count: learning_rate)

    def init(params) -> KFACState:
        shapes = [_block_matrix(params, block).shape for block in plan.kronecker]
        factors = tuple(Factors(jnp.eye(rows), jnp.eye(out)) for rows, out in shapes)
        return KFACState(
            count=jnp.zeros((), jnp.int32),
            factors=factors,
            eigen=tuple(_eigen(f) for f in factors),
            momentum=jax.tree.map(jnp.zeros_like, params),
            trust_scale=jnp.ones(()),
        )

    def update(grads, state: KFACState, params=None, *, factors: Mapping[Path, Factors], learning_rate=None, **_):
        del params
        decay = jnp.where(state.count == 0, 0.0, stats_decay)
        running = tuple(
            jax.tree.map(lambda old, new: decay * old + (1.0 - decay) * new, old_factors, factors[block.layer])
            for old_factors, block in zip(state.factors, plan.kronecker)
        )
        if inverse_every == 1:
            eigen = tuple(_eigen(f) for f in running)
        else:
            eigen = jax.lax.cond(
                state.count % inverse_every == 0,
                lambda: tuple(_eigen(f) for f in running),
                lambda: state.eigen,
            )
        step = natural_gradient(plan, eigen, grads, damping)
        lr = schedule(state.count) if learning_rate is None else learning_rate
        scale = trust_region_scale(grads, step, lr, kl_clip)
        velocity = jax.tree.map(lambda m, s: momentum * m + scale * s, state.momentum, step)
        updates = jax.tree.map(lambda v: -lr * v, velocity)
        return updates, KFACState(state.count + 1, running, eigen, velocity, scale)

    return optax.GradientTransformationExtraArgs(init, update)
