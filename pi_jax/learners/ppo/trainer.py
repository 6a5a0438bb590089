"""PPO's learner: the clipped surrogate, Adam, `num_epochs` epochs of minibatches of whole sequences.

`PPOTrainer(config, env)` is the shared on-policy program (`pi_jax.learners.onpolicy.trainer`) with
PPO's `learn`: the epochs over one rollout, each a pass in `num_minibatches` minibatches of
`num_envs // num_minibatches` whole environment sequences. Two options bound how far one update
moves the policy: `target_kl` (the update's remaining steps are skipped once a minibatch's KL
passes 1.5 x target_kl) and `lstm_learning_rate_scale` (the recurrent branch's Adam step as a
multiple of the others').
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import optax

from pi_jax.config import POLICY_BRANCHES, Config
from pi_jax.learners.onpolicy.diagnostics import KL_TARGET, group_norms, update_diagnostics
from pi_jax.learners.onpolicy.param_groups import group_mask
from pi_jax.learners.onpolicy.rollout import SequenceBatch
from pi_jax.learners.onpolicy.trainer import OnPolicyTrainer, TrainState
from pi_jax.learners.ppo.losses import LossSettings, ppo_loss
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
            *_branch_step_scales(config),
        )
        self.learning_rate = learning_rate if callable(learning_rate) else optax.constant_schedule(learning_rate)
        """Adam's step size at a step count (num_epochs x num_minibatches steps per update)."""
        self.loss_settings = LossSettings.of(config)
        """The five values `ppo_loss` reads."""

    def _minibatch_step(self, carry, batch: SequenceBatch):
        """One Adam step on `batch`; carry (params, opt_state, stopped). Once `stopped` (target_kl),
        the step is computed but not taken: params and opt_state stay as they are."""
        params, opt_state, stopped = carry
        grad_fn = jax.value_and_grad(ppo_loss, has_aux=True)
        (loss, diagnostics), grads = grad_fn(params, batch, self.policy.apply, self.value.apply, self.loss_settings)
        updates, new_opt_state = self.optimizer.update(grads, opt_state, params)
        new_params = optax.apply_updates(params, updates)
        if self.config.target_kl is not None:
            stopped = stopped | (diagnostics["approx_kl"] > 1.5 * self.config.target_kl)
            new_params, new_opt_state = jax.tree.map(
                lambda new, old: jnp.where(stopped, old, new), (new_params, new_opt_state), (params, opt_state)
            )
        step_metrics = {"loss": loss, **diagnostics, **group_norms(grads, "grad_norm"), "taken": ~stopped}
        return (new_params, new_opt_state, stopped), step_metrics

    def _epoch(self, carry, key, data: SequenceBatch):
        """One pass over the rollout in minibatches of whole environment sequences."""
        c = self.config
        order = minibatch_order(key, c)
        return jax.lax.scan(lambda carry, envs: self._minibatch_step(carry, sequences(data, envs)), carry, order)

    def learn(
        self, state: TrainState, data: SequenceBatch, epoch_key: jax.Array
    ) -> tuple[TrainState, dict[str, jax.Array]]:
        """The PPO epochs on one rollout `data` [T, N, ...] (from `collect`); the losses and
        gradient norms averaged over the minibatch steps, and what the update did
        (pi_jax.learners.onpolicy.diagnostics)."""
        (params, opt_state, _), steps = jax.lax.scan(
            lambda carry, k: self._epoch(carry, k, data),
            (state.params, state.opt_state, jnp.bool_(False)),
            jax.random.split(epoch_key, self.config.num_epochs),
        )
        taken = steps.pop("taken")
        c = self.config
        new_state = state.replace(params=params, opt_state=opt_state, update_count=state.update_count + 1)
        return new_state, {
            **jax.tree.map(jnp.mean, steps),
            "kl_past_target": jnp.mean(taken & (steps["approx_kl"] > KL_TARGET)),
            "steps_taken": jnp.mean(taken),
            **update_diagnostics(state.params, params, data, self.policy.apply),
            "log_std": params["log_std"].mean(),
            "learning_rate": self.learning_rate(state.update_count * c.num_epochs * c.num_minibatches),
        }


def minibatch_order(key: jax.Array, config: Config) -> jax.Array:
    """[num_minibatches, envs_per_minibatch] one epoch's environments, minibatch by minibatch."""
    return jax.random.permutation(key, config.num_envs).reshape(config.num_minibatches, config.envs_per_minibatch)


def sequences(data: SequenceBatch, envs: jax.Array) -> SequenceBatch:
    """The whole sequences [T, len(envs), ...] of environments `envs` in the rollout `data` [T, N, ...]."""
    return SequenceBatch(
        carry=jax.tree.map(lambda x: x[envs], data.carry),
        **{name: getattr(data, name)[:, envs] for name in SequenceBatch._fields if name != "carry"},
    )


def _branch_step_scales(config: Config) -> list[optax.GradientTransformation]:
    """The transformations after Adam that scale one branch's step: the LSTM branch's by
    `lstm_learning_rate_scale`, or none at a scale of 1 or for a policy without that branch (whose
    program and optimiser state are then exactly those of plain Adam)."""
    if config.lstm_learning_rate_scale == 1.0 or "lstm" not in POLICY_BRANCHES[config.policy]:
        return []
    return [optax.masked(optax.scale(config.lstm_learning_rate_scale), lambda params: group_mask(params, "lstm"))]
