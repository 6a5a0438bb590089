"""The policies' action distribution: a diagonal Gaussian with a state-independent log-std."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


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

    def kl(self, other: DiagonalGaussian) -> jax.Array:
        """Per-component KL(self || other) [..., A]: log(s'/s) + (s^2 + (m' - m)^2) / (2 s'^2) - 1/2,
        its std part written with expm1 so that a small change of the std keeps its
        (second-order) KL in float32."""
        change = other.log_std - self.log_std
        std_part = change + 0.5 * jnp.expm1(-2.0 * change)
        return std_part + 0.5 * jnp.square(other.mean - self.mean) * jnp.exp(-2.0 * other.log_std)


def sampled_kl(log_ratio: jax.Array) -> jax.Array:
    """Mean KL(old || new) estimated from the old policy's samples, `log_ratio` [...] being
    log new(a) - log old(a) at each sampled action: the (r - 1) - log r estimator, unbiased
    and never negative (Schulman's k3), which PPO logs as `approx_kl`."""
    return ((jnp.exp(log_ratio) - 1.0) - log_ratio).mean()


def gaussian(mean: jax.Array, log_std: jax.Array) -> DiagonalGaussian:
    """The policy's action distribution for `mean` [..., A] and a state-independent `log_std` [A]."""
    return DiagonalGaussian(mean, log_std)
