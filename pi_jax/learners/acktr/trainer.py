"""ACKTR (Wu et al. 2017): the actor-critic loss stepped along K-FAC's natural gradient, one step
per rollout, inside the same compiled, seed-vmapped program as PPO.

`ACKTRTrainer` is the shared on-policy program (`pi_jax.learners.onpolicy.trainer`: acting, GAE, reward
and observation normalisation, episode records, chunks of updates) with ACKTR's `learn`:

    collect(state)             -> data [T, N]          (as PPO)
    grads   = d acktr_loss     over the whole rollout
    factors = fisher_factors   the curvature of the same rollout (pi_jax.learners.acktr.curvature)
    kfac.update(grads, factors) -> precondition, trust region, momentum, step

With `value_fit: separate` the policy's K-FAC steps only the policy (and log_std) on the policy
loss, and the value network is then fitted by a K-FAC of its own, `value_fit_steps` steps on the
squared error to the returns (`fit_value`), as Baselines' original continuous-control ACKTR.

Hyperparameters: `configs/acktr.yaml` (the paper's where it states them, OpenAI Baselines'
refactored ACKTR where it is silent) and `configs/acktr_cont.yaml` (Baselines' original
continuous-control ACKTR, acktr_cont.py; docs/acktr.md compares the two).

Two metrics columns mean something else than for PPO: `approx_kl` is
the KL of the new policy from the old on the rollout, measured after the step (PPO: during the
epochs), and `clip_fraction` the part of the natural-gradient step the trust region cut off
(1 - scale; PPO: the fraction of clipped ratios).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax

from pi_jax.config import Config
from pi_jax.learners.acktr import curvature, kfac
from pi_jax.learners.onpolicy.diagnostics import group_norms, update_diagnostics
from pi_jax.learners.onpolicy.gaussian import gaussian, sampled_kl
from pi_jax.learners.onpolicy.rollout import SequenceBatch
from pi_jax.learners.onpolicy.trainer import OnPolicyTrainer, TrainState, over_seeds
from pi_jax.tasks.envs import Env


def acktr_loss(params: dict, batch: SequenceBatch, policy_apply, value_apply, config: Config):
    """Baselines' ACKTR loss over whole sequences: -A log pi(a) + value_coef (V - R)^2 - entropy_coef H.

    `params` is {"policy": ..., "log_std": [action_size], "value": ...}; returns (loss, diagnostics)."""
    _, mean = policy_apply(params["policy"], batch.carry, batch.obs, batch.starts)
    dist = gaussian(mean, params["log_std"])
    advantages = batch.advantages
    if config.normalize_advantages:
        advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
    policy_loss = -(advantages * dist.log_prob(batch.actions).sum(-1)).mean()
    value_loss = jnp.square(value_apply(params["value"], batch.obs) - batch.returns).mean()
    entropy = dist.entropy().sum(-1).mean()
    loss = policy_loss + config.value_coef * value_loss - config.entropy_coef * entropy
    return loss, {"policy_loss": policy_loss, "value_loss": value_loss, "entropy": entropy}


def policy_kl(params: dict, batch: SequenceBatch, policy_apply) -> jax.Array:
    """Mean over the rollout of KL(old || new) estimated from the old policy's samples: the
    estimator PPO logs as `approx_kl` (`sampled_kl`)."""
    _, mean = policy_apply(params["policy"], batch.carry, batch.obs, batch.starts)
    log_ratio = gaussian(mean, params["log_std"]).log_prob(batch.actions).sum(-1) - batch.log_probs
    return sampled_kl(log_ratio)


class ACKTRTrainer(OnPolicyTrainer):
    """ACKTR for one seed; pure methods, hyperparameters from `config`."""

    def __init__(self, config: Config, env: Env):
        super().__init__(config, env)
        self.plan = curvature.plan(self.policy, self.value, self.abstract_params(), config, env.observation_size)
        self.separate = config.value_fit == "separate"
        if self.separate:  # each network its own K-FAC (acktr_cont.py's policy and value function)
            self.policy_plan = kfac.restricted(self.plan, curvature.POLICY_PART)
            self.value_plan = kfac.restricted(self.plan, curvature.VALUE_PART)
            self.value_optimizer = kfac.kfac(
                self.value_plan,
                config.value_learning_rate,
                momentum=config.kfac_momentum,
                kl_clip=config.value_kfac_kl_clip,
                damping=config.value_kfac_damping,
                stats_decay=config.value_kfac_stats_decay,
                inverse_every=config.kfac_inverse_every,
            )
        total_steps = config.num_updates
        learning_rate = (
            optax.linear_schedule(config.learning_rate, 0.0, total_steps)
            if config.anneal_learning_rate
            else config.learning_rate
        )
        self.learning_rate = learning_rate if callable(learning_rate) else (lambda count: learning_rate)
        self.optimizer = kfac.kfac(
            self.policy_plan if self.separate else self.plan,
            learning_rate,
            momentum=config.kfac_momentum,
            kl_clip=config.kfac_kl_clip,
            damping=config.kfac_damping,
            stats_decay=config.kfac_stats_decay,
            inverse_every=config.kfac_inverse_every,
        )
        if config.kfac_desired_kl is not None:  # the step size adapts to the KL (acktr_cont.py)
            self.optimizer = kfac.kl_adaptive(self.optimizer, config.learning_rate)

    def init_opt_state(self, params: dict):
        if not self.separate:
            return self.optimizer.init(params)
        return SeparateOptState(
            self.optimizer.init(curvature.part(params, curvature.POLICY_PART)),
            self.value_optimizer.init(curvature.part(params, curvature.VALUE_PART)),
        )

    def abstract_params(self):
        """The parameters' shapes (nothing computed): what the block plan is made from."""
        return jax.eval_shape(self.init_params, jax.random.PRNGKey(0))

    def learn_seeds(self, states: TrainState, data: SequenceBatch, keys: jax.Array):
        """`learn` for all seeds [S], one after another (`lax.map`).

        The faster layout for K-FAC's many small matrix operations: on 5 hopper seeds 0.14 s per
        update, against 0.16 s vmapped as PPO's are (docs/performance.md).
        """
        return over_seeds(self.learn, "map")(states, data, keys)

    def learn(self, state: TrainState, data: SequenceBatch, key: jax.Array) -> tuple[TrainState, dict]:
        """One K-FAC step of the policy on the whole rollout `data` [T, N, ...]; the value network
        steps with it (`value_fit: joint`) or is fitted by its own K-FAC (`separate`)."""
        params = state.params
        policy_opt_state = state.opt_state.policy if self.separate else state.opt_state
        if self.separate:
            policy_key, value_key = jax.random.split(key)
            stepped = curvature.part(params, curvature.POLICY_PART)
            loss_config = self.config.replace(value_coef=0.0)  # the value loss is only reported
        else:
            policy_key, stepped, loss_config = key, params, self.config
        (loss, diagnostics), grads = jax.value_and_grad(
            lambda p: acktr_loss({**params, **p}, data, self.policy.apply, self.value.apply, loss_config), has_aux=True
        )(stepped)
        plan = self.policy_plan if self.separate else self.plan
        factors = curvature.fisher_factors(plan, self.policy, self.value, params, data, policy_key)
        adaptive = self.config.kfac_desired_kl is not None
        step_size = policy_opt_state.step_size if adaptive else self.learning_rate(policy_opt_state.count)
        updates, policy_opt_state = self.optimizer.update(grads, policy_opt_state, stepped, factors=factors)
        params = {**params, **optax.apply_updates(stepped, updates)}
        kl = policy_kl(params, data, self.policy.apply)
        if adaptive:
            policy_opt_state = policy_opt_state._replace(
                step_size=kfac.adapted_step_size(step_size, kl, self.config.kfac_desired_kl)
            )
        opt_state = policy_opt_state
        if self.separate:
            start = curvature.part(params, curvature.VALUE_PART)
            value_params, value_opt_state, value_grads = self.fit_value(start, state.opt_state.value, data, value_key)
            grads = {**grads, **value_grads}  # reported: the gradient at the fit's first step
            params = {**params, **value_params}
            opt_state = SeparateOptState(policy_opt_state, value_opt_state)
        metrics = {
            "loss": loss,
            **diagnostics,
            "approx_kl": kl,
            "clip_fraction": 1.0 - (policy_opt_state.kfac if adaptive else policy_opt_state).trust_scale,
            "log_std": params["log_std"].mean(),
            "learning_rate": jnp.asarray(step_size, jnp.float32),
            **group_norms(grads, "grad_norm"),
            **update_diagnostics(state.params, params, data, self.policy.apply),
            "kl_past_target": jnp.float32(0.0),  # its one step starts from the rollout's policy: KL 0
            "steps_taken": jnp.float32(1.0),
        }
        new_state = state.replace(params=params, opt_state=opt_state, update_count=state.update_count + 1)
        return new_state, metrics

    def value_error(self, data: SequenceBatch, value_params: dict) -> jax.Array:
        """The mean squared error of the value network {"value": ...} to the returns of `data`."""
        return jnp.square(self.value.apply(value_params["value"], data.obs) - data.returns).mean()

    def fit_value(self, value_params: dict, opt_state: kfac.KFACState, data: SequenceBatch, key: jax.Array):
        """`value_fit_steps` K-FAC steps of the value network {"value": ...} on `value_error`, each
        with the statistics at its current weights (acktr_cont.py's `NeuralNetValueFunction.fit`).
        Returns (the fitted {"value": ...}, the value optimiser's state, the gradient of the first step)."""

        def step(carry, step_key):
            value_params, opt_state = carry
            grads = jax.grad(self.value_error, argnums=1)(data, value_params)
            factors = curvature.value_fisher_factors(self.value_plan, self.value, value_params, data, step_key)
            updates, opt_state = self.value_optimizer.update(grads, opt_state, value_params, factors=factors)
            return (optax.apply_updates(value_params, updates), opt_state), grads

        keys = jax.random.split(key, self.config.value_fit_steps)
        (value_params, opt_state), grads = jax.lax.scan(step, (value_params, opt_state), keys)
        return value_params, opt_state, jax.tree.map(lambda g: g[0], grads)


class SeparateOptState(NamedTuple):
    """The optimiser state under `value_fit: separate`."""

    policy: Any
    """The policy's K-FAC (of {"policy", "log_std"})."""
    value: kfac.KFACState
    """The value network's own K-FAC (of {"value"})."""
