"""The curvature ACKTR steps with: which K-FAC block each parameter gets, and the Fisher
statistics of one rollout, following OpenAI Baselines' ACKTR (`baselines/acktr/acktr.py`).

Blocks (`plan`), for the parameter tree {"policy", "log_std", "value"} of every policy:
- every `nn.Dense` (the linear branch, the MLPs, the LSTM's head, the value network): A (x) G;
- each LSTM layer: W_x with the bias, A (x) G over all T x N steps, and W_h, h_{t-1} (x) G with
  the same G (`pi_jax.models.lstm.tapped_lstm`);
- `log_std`: its exact Fisher, 2 per dimension (for a Gaussian, E[(d log p / d log sigma)^2] = 2).

Statistics (`fisher_factors`): the policy's from the negative log-likelihood of actions drawn
from the current policy itself (not the rollout's), the value function's from a Gauss-Newton
term, the squared distance to its own output plus unit Gaussian noise, as Baselines'
`vf_fisher_loss` (coefficient 1).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from pi_jax.learners.acktr import kfac
from pi_jax.learners.onpolicy.gaussian import gaussian
from pi_jax.learners.onpolicy.rollout import SequenceBatch
from pi_jax.models import lstm, taps

POLICY, VALUE = ("policy", "params"), ("value", "params")
"""Where the two networks' flax parameters sit in the trainer's parameter tree."""
POLICY_PART, VALUE_PART = ("policy", "log_std"), ("value",)
"""The top-level keys of the parameters each optimiser steps under `value_fit: separate`."""
LOG_STD_FISHER = 2.0


def dummy_batch(config, observation_size: int, carry) -> SequenceBatch:
    """Zeros in the shapes of one rollout [T, N, ...] (enough to trace the networks)."""
    t, n = config.rollout_length, config.num_envs
    zeros = jnp.zeros((t, n))
    return SequenceBatch(
        carry=carry,
        obs=jnp.zeros((t, n, observation_size)),
        starts=jnp.zeros((t, n), bool),
        actions=jnp.zeros((t, n, 1)),
        log_probs=zeros,
        values=zeros,
        advantages=zeros,
        returns=zeros,
    )


def _apply_both(policy, value, params, batch: SequenceBatch, perturbations=None):
    """(policy mean [T, N, A], values [T, N], the recorded inputs of every tapped layer)."""
    with taps.recording(POLICY, perturbations) as policy_record:
        _, mean = policy.apply(params["policy"], batch.carry, batch.obs, batch.starts)
    values, value_inputs = _apply_value(value, params, batch, perturbations)
    return mean, values, policy_record.inputs | value_inputs


def _apply_value(value, params, batch: SequenceBatch, perturbations=None):
    """(values [T, N], the recorded inputs of the value network's layers)."""
    with taps.recording(VALUE, perturbations) as record:
        values = value.apply(params["value"], batch.obs)
    return values, record.inputs


def _value_fisher(values: jax.Array, key) -> jax.Array:
    """Baselines' Gauss-Newton term of the value function: the mean of (V - stop(V + noise))^2,
    unit Gaussian noise."""
    noisy = jax.lax.stop_gradient(values + jax.random.normal(key, values.shape))
    return jnp.square(values - noisy).mean()


def recorded_shapes(policy, value, params, batch: SequenceBatch) -> dict:
    """{layer: shape of its recorded input}, traced only; `params` may be abstract."""
    return jax.eval_shape(lambda p: _apply_both(policy, value, p, batch)[2], params)


def plan(policy, value, params, config, observation_size: int) -> kfac.Blocks:
    """The block of every parameter (module docstring); `params` may be abstract (shapes only)."""
    batch = dummy_batch(config, observation_size, policy.initial_carry((config.num_envs,)))
    inputs = recorded_shapes(policy, value, params, batch)
    return kfac.blocks(
        params,
        list(inputs),
        special=lstm.kfac_blocks(inputs),
        exact_diagonals={("log_std",): LOG_STD_FISHER},
    )


def fisher_loss(policy, value, params, batch: SequenceBatch, key):
    """The loss whose per-sample gradients give the Fisher: `loss(perturbations)` -> (the mean
    over T x N of -log pi(a~) with a~ drawn from the policy, plus (V - stop(V + noise))^2;
    the recorded inputs of every tapped layer)."""
    policy_key, value_key = jax.random.split(key)

    def loss(perturbations):
        mean, values, inputs = _apply_both(policy, value, params, batch, perturbations)
        dist = gaussian(mean, params["log_std"])
        sampled = jax.lax.stop_gradient(dist.sample(policy_key))
        policy_fisher = -dist.log_prob(sampled).sum(-1).mean()
        return policy_fisher + _value_fisher(values, value_key), inputs

    return loss


def zero_perturbations(blocks: kfac.Blocks, policy, value, params, batch: SequenceBatch) -> dict:
    return kfac.zero_perturbations(blocks, params, recorded_shapes(policy, value, params, batch))


def fisher_factors(blocks: kfac.Blocks, policy, value, params, batch: SequenceBatch, key) -> dict:
    """{block layer: kfac.Factors} of the rollout `batch` [T, N, ...]."""
    perturbations = zero_perturbations(blocks, policy, value, params, batch)
    return kfac.fisher_factors(fisher_loss(policy, value, params, batch, key), perturbations, blocks)


def part(params: dict, keys) -> dict:
    """The subtree of `params` under the top-level `keys` (POLICY_PART or VALUE_PART)."""
    return {key: params[key] for key in keys}


def value_fisher_factors(blocks: kfac.Blocks, value, params, batch: SequenceBatch, key) -> dict:
    """{value layer: kfac.Factors}: the value network's Gauss-Newton statistics alone, from the
    squared distance to its own output plus unit Gaussian noise (as `fisher_loss`'s value term).
    `params` holds at least "value"; `blocks` is the value network's plan (`kfac.restricted`)."""
    shapes = jax.eval_shape(lambda p: _apply_value(value, p, batch)[1], params)
    perturbations = kfac.zero_perturbations(blocks, params, shapes)

    def loss(perturbations):
        values, inputs = _apply_value(value, params, batch, perturbations)
        return _value_fisher(values, key), inputs

    return kfac.fisher_factors(loss, perturbations, blocks)
