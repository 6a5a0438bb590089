"""ACKTR (Wu et al. 2017): the actor-critic loss stepped along K-FAC's natural gradient, one step
per rollout, inside the same compiled, seed-vmapped program as PPO.

`ACKTRTrainer` is the shared on-policy program (`pi_jax.learners.onpolicy.trainer`: acting, GAE, reward
and observation normalisation, episode records, chunks of updates) with ACKTR's `learn`:

    collect(state)             -> data [T, N]          (as PPO)
    grads   = d acktr_loss     over the whole rollout
    factors = fisher_factors   the curvature of the same rollout (pi_jax.learners.acktr.curvature)
    kfac.update(grads, factors) -> precondition, trust region, momentum, step

Hyperparameters: `configs/acktr.yaml` (the paper's where it states them, OpenAI Baselines'
ACKTR where it is silent). Two metrics columns mean something else than for PPO: `approx_kl` is
the KL of the new policy from the old on the rollout, measured after the step (PPO: during the
epochs), and `clip_fraction` the part of the natural-gradient step the trust region cut off
(1 - scale; PPO: the fraction of clipped ratios).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import optax

from pi_jax.config import Config
from pi_jax.learners.acktr import curvature, kfac
from pi_jax.learners.onpolicy.diagnostics import group_norms, update_diagnostics
from pi_jax.learners.onpolicy.gaussian import gaussian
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
    (r - 1) - log r estimator, as PPO's `approx_kl`."""
    _, mean = policy_apply(params["policy"], batch.carry, batch.obs, batch.starts)
    log_ratio = gaussian(mean, params["log_std"]).log_prob(batch.actions).sum(-1) - batch.log_probs
    return ((jnp.exp(log_ratio) - 1.0) - log_ratio).mean()


class ACKTRTrainer(OnPolicyTrainer):
    """ACKTR for one seed; pure methods, hyperparameters from `config`."""

    def __init__(self, config: Config, env: Env):
        super().__init__(config, env)
        self.plan = curvature.plan(self.policy, self.value, self.abstract_params(), config, env.observation_size)
        total_steps = config.num_updates
        learning_rate = (
            optax.linear_schedule(config.learning_rate, 0.0, total_steps)
            if config.anneal_learning_rate
            else config.learning_rate
        )
        self.learning_rate = learning_rate if callable(learning_rate) else (lambda count: learning_rate)
        self.optimizer = kfac.kfac(
            self.plan,
            learning_rate,
            momentum=config.kfac_momentum,
            kl_clip=config.kfac_kl_clip,
            damping=config.kfac_damping,
            stats_decay=config.kfac_stats_decay,
            inverse_every=config.kfac_inverse_every,
        )
        if config.kfac_desired_kl is not None:  # the step size adapts to the KL (acktr_cont.py)
            self.optimizer = kfac.kl_adaptive(self.optimizer, config.learning_rate)

    def abstract_params(self):
        """The parameters' shapes (nothing computed): what the block plan is made from."""
        return jax.eval_shape(self.init_params, jax.random.PRNGKey(0))

    def learn_seeds(self, states: TrainState, data: SequenceBatch, keys: jax.Array):
        """`learn` for all seeds [S], one after another (`lax.map`).

        Vmapped, as PPO's are, the seeds' updates hung on jaxlib 0.10 until K-FAC's eigh ran one
        matrix per call (`kfac.eigh`); now both finish, equally fast on the 5-seed hopper chunk
        (docs/xla-hangs.md), and `lax.map` keeps the committed ACKTR results bit for bit.
        """
        return over_seeds(self.learn, "map")(states, data, keys)

    def learn(self, state: TrainState, data: SequenceBatch, key: jax.Array) -> tuple[TrainState, dict]:
        """One K-FAC step on the whole rollout `data` [T, N, ...]."""
        params = state.params
        (loss, diagnostics), grads = jax.value_and_grad(acktr_loss, has_aux=True)(
            params, data, self.policy.apply, self.value.apply, self.config
        )
        factors = curvature.fisher_factors(self.plan, self.policy, self.value, params, data, key)
        adaptive = self.config.kfac_desired_kl is not None
        step_size = state.opt_state.step_size if adaptive else self.learning_rate(state.opt_state.count)
        updates, opt_state = self.optimizer.update(grads, state.opt_state, params, factors=factors)
        params = optax.apply_updates(params, updates)
        kl = policy_kl(params, data, self.policy.apply)
        if adaptive:
            opt_state = opt_state._replace(step_size=kfac.adapted_step_size(step_size, kl, self.config.kfac_desired_kl))
        metrics = {
            "loss": loss,
            **diagnostics,
            "approx_kl": kl,
            "clip_fraction": 1.0 - (opt_state.kfac if adaptive else opt_state).trust_scale,
            "log_std": params["log_std"].mean(),
            "learning_rate": jnp.asarray(step_size, jnp.float32),
            **group_norms(grads, "grad_norm"),
            **update_diagnostics(state.params, params, data, self.policy.apply),
            "kl_past_target": jnp.float32(0.0),  # its one step starts from the rollout's policy: KL 0
        }
        new_state = state.replace(params=params, opt_state=opt_state, update_count=state.update_count + 1)
        return new_state, metrics
