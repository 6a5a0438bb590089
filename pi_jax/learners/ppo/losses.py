"""The PPO loss for a minibatch of whole environment sequences."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pi_jax.config import Config
from pi_jax.learners.onpolicy.gaussian import gaussian, sampled_kl
from pi_jax.learners.onpolicy.rollout import SequenceBatch


class LossSettings(NamedTuple):
    """The five config values the loss reads (`of(config)`)."""

    clip_epsilon: float
    """The ratio's clip range, and the value step's (`clip_value_loss`)."""
    normalize_advantages: bool
    """Standardise the advantages over the minibatch."""
    clip_value_loss: bool
    value_coef: float
    entropy_coef: float

    @classmethod
    def of(cls, config: Config) -> LossSettings:
        return cls(*(getattr(config, name) for name in cls._fields))


def ppo_loss(
    params: dict,
    batch: SequenceBatch,
    policy_apply,
    value_apply,
    config: LossSettings,
) -> tuple[jax.Array, dict[str, jax.Array]]:
    """Clipped surrogate + value loss - entropy bonus, re-running the policy over the sequence.

    `params` is {"policy": ..., "log_std": [action_size], "value": ...}; `config` the loss's own
    settings (a `Config` has them too).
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
        "approx_kl": sampled_kl(log_ratio),
        "clip_fraction": (jnp.abs(ratio - 1.0) > config.clip_epsilon).mean(),
    }
    return loss, diagnostics
