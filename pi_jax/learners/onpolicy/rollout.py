"""Acting in the environments: one rollout of T steps for the N environments of a seed, and the
learner's data made from it (`SequenceBatch`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from flax import struct

from pi_jax.learners.acting import policy_mean, step_envs
from pi_jax.learners.onpolicy.gaussian import gaussian
from pi_jax.tasks.envs import Env, EnvState


@struct.dataclass
class EpisodeCounters:
    """Running totals of the current episode of each environment, [N] each (raw rewards)."""

    returns: jax.Array
    lengths: jax.Array


class Trajectory(NamedTuple):
    """One rollout, time-major [T, N, ...]. Observations are raw (not normalised)."""

    obs: jax.Array
    starts: jax.Array
    """bool: obs is the first observation of an episode (the policy carry was reset)."""
    actions: jax.Array
    """Gaussian samples, before clipping to the action range."""
    log_probs: jax.Array
    rewards: jax.Array
    """Raw task rewards."""
    terminations: jax.Array
    truncations: jax.Array
    final_obs: jax.Array
    """The observation each step reached, before an automatic reset."""
    episode_returns: jax.Array
    episode_lengths: jax.Array
    """Return and length of the episode that ended at this step (0 where none did)."""

    @property
    def dones(self) -> jax.Array:
        """bool: an episode ended at this step, by termination or by the time limit."""
        return jnp.logical_or(self.terminations, self.truncations)


class ActorState(NamedTuple):
    """What acting carries from step to step, [N, ...] each."""

    env_state: EnvState
    carry: Any
    starts: jax.Array
    counters: EpisodeCounters


def collect_rollout(
    env: Env,
    policy_apply: Callable,
    normalize: Callable[[jax.Array], jax.Array],
    params: dict,
    actor: ActorState,
    key: jax.Array,
    length: int,
) -> tuple[ActorState, Trajectory]:
    """Runs the stochastic policy for `length` steps in every environment of one seed.

    `normalize` maps raw observations to what the policy sees. The policy carry
    is reset inside the network wherever `starts` is True.
    """

    def step(actor: ActorState, step_key: jax.Array):
        obs = actor.env_state.obs
        carry, mean = policy_mean(policy_apply, params["policy"], actor.carry, normalize(obs), actor.starts)
        dist = gaussian(mean, params["log_std"])
        actions = dist.sample(step_key)
        log_probs = dist.log_prob(actions).sum(-1)
        env_state, info = step_envs(env, actor.env_state, actions)

        done = info.done
        returns = actor.counters.returns + info.reward
        lengths = actor.counters.lengths + 1
        counters = EpisodeCounters(returns=jnp.where(done, 0.0, returns), lengths=jnp.where(done, 0, lengths))
        record = Trajectory(
            obs=obs,
            starts=actor.starts,
            actions=actions,
            log_probs=log_probs,
            rewards=info.reward,
            terminations=info.terminated,
            truncations=info.truncated,
            final_obs=info.final_obs,
            episode_returns=jnp.where(done, returns, 0.0),
            episode_lengths=jnp.where(done, lengths, 0),
        )
        return ActorState(env_state, carry, done, counters), record

    return jax.lax.scan(step, actor, jax.random.split(key, length))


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
