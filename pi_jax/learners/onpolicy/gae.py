"""Generalised advantage estimation that tells termination from truncation."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def compute_gae(
    rewards: jax.Array,
    values: jax.Array,
    next_values: jax.Array,
    terminations: jax.Array,
    truncations: jax.Array,
    gamma: float,
    gae_lambda: float,
) -> tuple[jax.Array, jax.Array]:
    """GAE(lambda) over a rollout; all inputs and outputs are [T, N].

    `next_values[t]` is V of the state reached by step t, before any automatic
    reset (so at a time-limit end it is the value of the episode's last state).

        delta_t = r_t + gamma * (1 - terminated_t) * next_values_t - values_t
        A_t     = delta_t + gamma * lambda * (1 - done_t) * A_{t+1}

    where done = terminated or truncated: a fall does not bootstrap, a time
    limit does, and neither lets advantages leak into the next episode.
    Returns (advantages, value targets = advantages + values).
    """
    not_terminated = 1.0 - terminations.astype(values.dtype)
    not_done = 1.0 - jnp.logical_or(terminations, truncations).astype(values.dtype)
    deltas = rewards + gamma * not_terminated * next_values - values

    def backward(next_advantage, step):
        delta, continues = step
        advantage = delta + gamma * gae_lambda * continues * next_advantage
        return advantage, advantage

    _, advantages = jax.lax.scan(backward, jnp.zeros_like(values[0]), (deltas, not_done), reverse=True)
    return advantages, advantages + values
