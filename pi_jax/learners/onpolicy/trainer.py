"""The compiled on-policy program both learners share: training state, acting, and chunks of updates.

`OnPolicyTrainer(config, env)` binds the hyperparameters; its methods are pure functions of
one seed's `TrainState`:

    init(key)                      -> TrainState
    collect(state)                 -> (TrainState, data, key, metrics)   acting, GAE, normalisation
    learn(state, data, key)        -> (TrainState, metrics)              the learner's own

One update is `collect`, then `learn`. A learner (`pi_jax.learners.ppo.trainer.PPOTrainer`,
`pi_jax.learners.acktr.trainer.ACKTRTrainer`) subclasses it with its optimiser (`self.optimizer`, an optax
transformation whose state is `TrainState.opt_state`) and its `learn`. `run_chunk(states,
num_updates)` runs K = updates_per_chunk updates of all seeds (leading axis [S]): acting for
the seeds as `config.rollout_batching` says, learning vmapped. The driver jits it.

Metrics are reduced inside the program to a handful of scalars per update.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

from pi_jax.console import quiet  # noqa: F401  (before brax: drops known, harmless messages)

# isort: split
from brax.training.acme import running_statistics, specs
from flax import struct

from pi_jax.config import Config
from pi_jax.learners.acting import normalize_observations
from pi_jax.learners.onpolicy.gae import compute_gae
from pi_jax.learners.onpolicy.rollout import ActorState, EpisodeCounters, SequenceBatch, Trajectory, collect_rollout
from pi_jax.models.networks import init_policy, init_value, make_policy, make_value
from pi_jax.tasks.envs import Env

RECENT_EPISODES = 10
"""How many finished training episodes `final_reward` averages."""

REWARD_CLIP = 10.0


@struct.dataclass
class TrainState:
    """Everything one seed's training carries from update to update."""

    params: dict
    """{"policy": flax params, "log_std": [action_size], "value": flax params}."""
    opt_state: Any
    obs_stats: running_statistics.RunningStatisticsState
    """Running mean/std of raw observations [obs_size]."""
    return_stats: running_statistics.RunningStatisticsState
    """Running std of the discounted return, for reward normalisation []."""
    discounted_return: jax.Array
    """[N] discounted return of the current episodes (reward normalisation)."""
    actor: ActorState
    """Environments, policy carry, episode-start flags and counters, [N, ...]."""
    recent_returns: jax.Array
    """[RECENT_EPISODES] returns of the last finished episodes (ring buffer)."""
    episodes_finished: jax.Array
    """int32 total finished training episodes."""
    key: jax.Array
    update_count: jax.Array
    """int32 updates done."""


class OnPolicyTrainer:
    """What PPO and ACKTR share for one seed; a subclass sets `self.optimizer` and `learn`."""

    def __init__(self, config: Config, env: Env):
        self.config = config
        self.env = env
        self.policy = make_policy(config, env.action_size)
        self.value = make_value(config)
        self.optimizer = None
        """An optax transformation over `params`, set by the learner."""

    # ------------------------------------------------------------------ init
    def init_params(self, key: jax.Array) -> dict:
        policy_key, value_key = jax.random.split(key)
        return {
            "policy": init_policy(self.policy, policy_key, self.env.observation_size),
            "log_std": jnp.full((self.env.action_size,), self.config.init_log_std, jnp.float32),
            "value": init_value(self.value, value_key, self.env.observation_size),
        }

    def init(self, key: jax.Array) -> TrainState:
        n = self.config.num_envs
        param_key, env_key, key = jax.random.split(key, 3)
        params = self.init_params(param_key)
        env_state = jax.vmap(self.env.reset)(jax.random.split(env_key, n))
        actor = ActorState(
            env_state=env_state,
            carry=self.policy.initial_carry((n,)),
            starts=jnp.ones((n,), bool),
            counters=EpisodeCounters(jnp.zeros((n,)), jnp.zeros((n,), jnp.int32)),
        )
        return TrainState(
            params=params,
            opt_state=self.init_opt_state(params),
            obs_stats=running_statistics.init_state(specs.Array((self.env.observation_size,), jnp.float32)),
            return_stats=running_statistics.init_state(specs.Array((), jnp.float32)),
            discounted_return=jnp.zeros((n,)),
            actor=actor,
            recent_returns=jnp.zeros((RECENT_EPISODES,)),
            episodes_finished=jnp.zeros((), jnp.int32),
            key=key,
            update_count=jnp.zeros((), jnp.int32),
        )

    def init_opt_state(self, params: dict):
        """The optimiser state of the initial `params`."""
        return self.optimizer.init(params)

    # --------------------------------------------------------------- pieces
    def normalize(self, obs_stats, obs: jax.Array) -> jax.Array:
        return normalize_observations(obs, obs_stats, self.config.normalize_observations)

    def scale_rewards(self, state: TrainState, traj: Trajectory):
        """Rewards the learner sees [T, N]; returns (rewards, return_stats, discounted_return)."""
        rewards = traj.rewards * self.config.reward_scale
        if not self.config.normalize_rewards:
            return rewards, state.return_stats, state.discounted_return
        done = traj.dones

        def accumulate(discounted, step):
            reward, ended = step
            discounted = discounted * self.config.gamma + reward
            return jnp.where(ended, 0.0, discounted), discounted

        discounted, returns = jax.lax.scan(accumulate, state.discounted_return, (rewards, done))
        return_stats = running_statistics.update(state.return_stats, returns)
        rewards = jnp.clip(rewards / return_stats.std, -REWARD_CLIP, REWARD_CLIP)
        return rewards, return_stats, discounted

    def record_episodes(self, state: TrainState, traj: Trajectory):
        """Pushes the episodes finished in `traj` into the recent-returns ring buffer."""
        done = traj.dones.reshape(-1)
        returns = traj.episode_returns.reshape(-1)
        slot = (state.episodes_finished + jnp.cumsum(done) - 1) % RECENT_EPISODES
        slot = jnp.where(done, slot, RECENT_EPISODES)  # out of range: dropped
        recent = state.recent_returns.at[slot].set(returns, mode="drop")
        return recent, state.episodes_finished + done.sum(dtype=jnp.int32)

    # --------------------------------------------------------------- update
    def collect(self, state: TrainState) -> tuple[TrainState, SequenceBatch, jax.Array, dict[str, jax.Array]]:
        """Acts for one rollout and prepares the learner's data; the parameters are unchanged.

        Returns the state after acting (environments, statistics, episode records
        and key moved on), the whole rollout as one `SequenceBatch` [T, N, ...], the
        key for `learn`'s minibatch order and the rollout's episode metrics.
        """
        c = self.config
        key, reset_key, rollout_key, epoch_key = jax.random.split(state.key, 4)
        actor = state.actor._replace(
            env_state=jax.vmap(self.env.resample_reset)(state.actor.env_state, jax.random.split(reset_key, c.num_envs))
        )
        normalize = lambda obs: self.normalize(state.obs_stats, obs)  # noqa: E731
        actor, traj = collect_rollout(
            self.env,
            self.policy.apply,
            normalize,
            state.params,
            actor,
            rollout_key,
            c.rollout_length,
        )
        obs = normalize(traj.obs)
        next_obs = normalize(traj.final_obs)
        obs_stats = (
            running_statistics.update(state.obs_stats, traj.obs) if c.normalize_observations else state.obs_stats
        )
        rewards, return_stats, discounted_return = self.scale_rewards(state, traj)

        values = self.value.apply(state.params["value"], obs)
        next_values = self.value.apply(state.params["value"], next_obs)
        advantages, returns = compute_gae(
            rewards,
            values,
            next_values,
            traj.terminations,
            traj.truncations,
            c.gamma,
            c.gae_lambda,
        )
        data = SequenceBatch(
            carry=state.actor.carry,
            obs=obs,
            starts=traj.starts,
            actions=traj.actions,
            log_probs=traj.log_probs,
            values=values,
            advantages=advantages,
            returns=returns,
        )
        recent_returns, episodes_finished = self.record_episodes(state, traj)
        done = traj.dones
        finished = done.sum(dtype=jnp.int32)
        metrics = {
            "episodes": finished,
            "episode_return": traj.episode_returns.sum() / jnp.maximum(finished, 1),
            "episode_length": traj.episode_lengths.sum() / jnp.maximum(finished, 1),
            "terminations": traj.terminations.sum(dtype=jnp.int32),
        }
        new_state = state.replace(
            obs_stats=obs_stats,
            return_stats=return_stats,
            discounted_return=discounted_return,
            actor=actor,
            recent_returns=recent_returns,
            episodes_finished=episodes_finished,
            key=key,
        )
        return new_state, data, epoch_key, metrics

    def learn(self, state: TrainState, data: SequenceBatch, key: jax.Array) -> tuple[TrainState, dict[str, jax.Array]]:
        """The learner's update on one rollout `data` [T, N, ...] (from `collect`)."""
        raise NotImplementedError

    def collect_seeds(self, states: TrainState):
        """`collect` for all seeds [S], batched as `config.rollout_batching` says."""
        return over_seeds(self.collect, self.config.rollout_batching)(states)

    def learn_seeds(self, states: TrainState, data: SequenceBatch, epoch_keys: jax.Array):
        """`learn` for all seeds [S], vmapped."""
        return jax.vmap(self.learn)(states, data, epoch_keys)

    def run_chunk(self, states: TrainState, num_updates: jax.Array):
        """Runs the first `num_updates` of `updates_per_chunk` update slots of all seeds.

        `states` has a leading seed axis [S]. Acting runs the seeds as
        `config.rollout_batching` says (one vmapped physics batch, or one seed
        after another), learning always vmaps them. `num_updates` is a traced
        scalar: the updates are a `fori_loop` to it, so the last, partial chunk
        of a run uses the same compiled program and computes only its updates
        (a `lax.cond` per slot would too, but slows every update down).
        Returns (states, metrics [S, updates_per_chunk]); skipped slots' metrics are 0.
        """

        @jax.jit  # traced once: `eval_shape` below and the loop body share the trace
        def update_all(states):
            states, data, epoch_keys, rollout_metrics = self.collect_seeds(states)
            states, learn_metrics = self.learn_seeds(states, data, epoch_keys)
            return states, {**rollout_metrics, **learn_metrics}

        metric_shapes = jax.eval_shape(update_all, states)[1]
        metrics = jax.tree.map(lambda s: jnp.zeros((*s.shape, self.config.updates_per_chunk), s.dtype), metric_shapes)

        def update_slot(index, carry):
            states, metrics = carry
            states, update_metrics = update_all(states)
            metrics = jax.tree.map(lambda m, x: m.at[..., index].set(x), metrics, update_metrics)
            return states, metrics

        return jax.lax.fori_loop(0, num_updates, update_slot, (states, metrics))


def over_seeds(fn: Callable, batching: str) -> Callable:
    """`fn` of one seed's arguments, applied to arguments with a leading seed axis.

    "vmap" batches the seeds together; "map" runs them one after another
    (`lax.map`), so each sees only its own batch.
    """
    if batching == "vmap":
        return jax.vmap(fn)
    return lambda *args: jax.lax.map(lambda xs: fn(*xs), args)
