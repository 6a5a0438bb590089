"""PPO's learner: the clipped surrogate, Adam, `num_epochs` epochs of minibatches of whole sequences.

`PPOTrainer(config, env)` is the shared on-policy program (`pi_jax.learners.onpolicy.trainer`) with
PPO's `learn`: the epochs over one rollout, each a pass in `num_minibatches` minibatches of
`num_envs // num_minibatches` whole environment sequences.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import optax

from pi_jax.config import Config
from pi_jax.learners.onpolicy.diagnostics import KL_TARGET, group_norms, update_diagnostics
from pi_jax.learners.onpolicy.rollout import SequenceBatch
from pi_jax.learners.onpolicy.trainer import OnPolicyTrainer, TrainState
from pi_jax.learners.ppo.losses import ppo_loss
from pi_jax.tasks.envs import Env


class PPOTrainer(OnPolicyTrainer):
    """Recurrent PPO for one seed; pure methods, hyperparameters from `config`."""

    def __init__(self, config: Config, env: Env):
        super().__init__(config, env)
        total_steps = config.num_updates * config.num_epochs * config.num_minibatches
        learning_rate = (
            optax.linear_schedule(config.learning_rate, 0.0, total_steps)
            if config.anneal_learning_rate
            else config.learning_rate
        )
        self.optimizer = optax.chain(
            optax.clip_by_global_norm(config.max_grad_norm),
            optax.adam(learning_rate, eps=config.adam_eps),
        )
        self.learning_rate = learning_rate if callable(learning_rate) else optax.constant_schedule(learning_rate)
        """Adam's step size at a step count (num_epochs x num_minibatches steps per update)."""

    def _minibatch_step(self, carry, batch: SequenceBatch):
        params, opt_state = carry
        grad_fn = jax.value_and_grad(ppo_loss, has_aux=True)
        (loss, diagnostics), grads = grad_fn(params, batch, self.policy.apply, self.value.apply, self.config)
        updates, opt_state = self.optimizer.update(grads, opt_state, params)
        params = optax.apply_updates(params, updates)
        return (params, opt_state), {"loss": loss, **diagnostics, **group_norms(grads, "grad_norm")}

    def _epoch(self, carry, key, data: SequenceBatch):
        """One pass over the rollout in minibatches of whole environment sequences."""
        c = self.config
        order = jax.random.permutation(key, c.num_envs).reshape(c.num_minibatches, c.envs_per_minibatch)

        def take(envs):
            return SequenceBatch(
                carry=jax.tree.map(lambda x: x[envs], data.carry),
                **{name: getattr(data, name)[:, envs] for name in SequenceBatch._fields if name != "carry"},
            )

        return jax.lax.scan(lambda carry, envs: self._minibatch_step(carry, take(envs)), carry, order)

    def learn(
        self, state: TrainState, data: SequenceBatch, epoch_key: jax.Array
    ) -> tuple[TrainState, dict[str, jax.Array]]:
        """The PPO epochs on one rollout `data` [T, N, ...] (from `collect`); the losses and
        gradient norms averaged over the minibatch steps, and what the update did
        (pi_jax.learners.onpolicy.diagnostics)."""
        (params, opt_state), steps = jax.lax.scan(
            lambda carry, k: self._epoch(carry, k, data),
            (state.params, state.opt_state),
            jax.random.split(epoch_key, self.config.num_epochs),
        )
        c = self.config
        new_state = state.replace(params=params, opt_state=opt_state, update_count=state.update_count + 1)
        return new_state, {
            **jax.tree.map(jnp.mean, steps),
            "kl_past_target": jnp.mean(steps["approx_kl"] > KL_TARGET),
            **update_diagnostics(state.params, params, data, self.policy.apply),
            "log_std": params["log_std"].mean(),
            "learning_rate": self.learning_rate(state.update_count * c.num_epochs * c.num_minibatches),
        }
