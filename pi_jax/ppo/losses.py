"""The PPO loss for a minibatch of whole environment sequences, and the Gaussian it uses."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from pi_jax.config import Config


class SequenceBatch(NamedTuple):
    """The learner's data for whole sequences of `b` environments: time-major [T, b, ...]
    except `carry`. `collect` returns the whole rollout as one (b = N); each minibatch is
    a SequenceBatch of N / num_minibatches of its environments."""

    carry: Any
    """Policy carry at the first step of the rollout, [b, ...]."""
    obs: jax.Array
    """[T, b, obs_size], normalised as the policy saw them."""
    starts: jax.Array
    """[T, b] bool, True at the first observation of an episode."""
    actions: jax.Array
    """[T, b, action_size], the Gaussian samples (before clipping to [-1, 1])."""
    log_probs: jax.Array
    values: jax.Array
    advantages: jax.Array
    returns: jax.Array
    """[T, b] each."""


class DiagonalGaussian(NamedTuple):
    """Gaussian over actions with independent components; `mean` [..., A], `log_std` [A].

    Chosen over brax's tanh-squashed normal to match the paper's Baselines PPO:
    samples are clipped to [-1, 1] by the environment step, and the log-prob is
    of the unclipped sample.
    """

    mean: jax.Array
    log_std: jax.Array

    def sample(self, key: jax.Array) -> jax.Array:
        return self.mean + jnp.exp(self.log_std) * jax.random.normal(key, self.mean.shape)

    def log_prob(self, x: jax.Array) -> jax.Array:
        """Per-component log-density [..., A]; sum over the last axis for the action's."""
        z = (x - self.mean) * jnp.exp(-self.log_std)
        return -0.5 * jnp.square(z) - self.log_std - 0.5 * jnp.log(2.0 * jnp.pi)

    def entropy(self) -> jax.Array:
        """Per-component entropy [..., A]."""
        return jnp.broadcast_to(self.log_std + 0.5 * jnp.log(2.0 * jnp.pi * jnp.e), self.mean.shape)


def gaussian(mean: jax.Array, log_std: jax.Array) -> DiagonalGaussian:
    """The policy's action distribution for `mean` [..., A] and a state-independent `log_std` [A]."""
    return DiagonalGaussian(mean, log_std)


def ppo_loss(
    params: dict,
    batch: SequenceBatch,
    policy_apply,
    value_apply,
    config: Config,
) -> tuple[jax.Array, dict[str, jax.Array]]:
    """Clipped surrogate + value loss - entropy bonus, re-running the policy over the sequence.

    `params` is {"policy": ..., "log_std": [action_size], "value": ...}.
    Returns (scalar loss, dict of scalar diagnostics).
    """
    _, mean = policy_apply(params["policy"], batch.carry, batch.obs, batch.starts)
    dist = gaussian(mean, params["log_std"])
    log_probs = dist.log_prob(batch.actions).sum(-1)
    log_ratio = log_probs - batch.log_probs
    ratio = jnp.exp(log_ratio)

    advantages = batch.advantages
    if config.normalize_advantages:
        advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
    clipped_ratio = jnp.clip(ratio, 1.0 - config.clip_epsilon, 1.0 + config.clip_epsilon)
    policy_loss = -jnp.minimum(ratio * advantages, clipped_ratio * advantages).mean()

    values = value_apply(params["value"], batch.obs)
    value_error = jnp.square(values - batch.returns)
    if config.clip_value_loss:
        clipped_values = batch.values + jnp.clip(values - batch.values, -config.clip_epsilon, config.clip_epsilon)
        value_error = jnp.maximum(value_error, jnp.square(clipped_values - batch.returns))
    value_loss = 0.5 * value_error.mean()

    entropy = dist.entropy().sum(-1).mean()
    loss = policy_loss + config.value_coef * value_loss - config.entropy_coef * entropy
    diagnostics = {
        "policy_loss": policy_loss,
        "value_loss": value_loss,
        "entropy": entropy,
        "approx_kl": ((ratio - 1.0) - log_ratio).mean(),
        "clip_fraction": (jnp.abs(ratio - 1.0) > config.clip_epsilon).mean(),
    }
    return loss, diagnostics
