"""One step of acting, written once for training rollouts, evaluation and `Policy`.

    raw obs [N, obs] --normalize_observations--> policy_mean --> mean [N, A]
        --(Gaussian sample while training)--> step_envs (clip to the action range, step every env)

Everything here is for one seed's batch of N environments and pure.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

from pi_jax.console import quiet  # noqa: F401  (before brax: drops known, harmless messages)

# isort: split
from brax.training.acme import running_statistics

OBS_CLIP = 10.0
"""Normalised observations are clipped to +-OBS_CLIP (as Baselines' VecNormalize)."""


def normalize_observations(obs: jax.Array, obs_stats, enabled: bool = True) -> jax.Array:
    """What the networks see: (obs - mean) / std, clipped to +-OBS_CLIP; `obs` [..., obs_size]."""
    if not enabled:
        return obs
    return running_statistics.normalize(obs, obs_stats, max_abs_value=OBS_CLIP)


def policy_mean(apply: Callable, policy_params, carry: Any, obs: jax.Array, starts: jax.Array):
    """One time step of a (recurrent) policy: obs [N, obs], starts [N] -> (carry, mean [N, A]).

    `apply(params, carry, obs [T, N, obs], starts [T, N])` is a policy network's apply (T = 1
    here); the carry is reset inside the network where `starts` is True.
    """
    carry, mean = apply(policy_params, carry, obs[None], starts[None])
    return carry, mean[0]


def weighted_mean(module, params, carry, obs, starts, weights):
    """The policy mean with branch i scaled by weights[i]; shapes as BranchPolicy.__call__."""
    carry, outputs = module.apply(params, carry, obs, starts, method="branches")
    mean = sum(w * outputs[name] for w, name in zip(weights, module.branch_names))
    return carry, mean


def step_envs(env, env_state, actions: jax.Array):
    """Steps every environment [N] with `actions` [N, A] clipped to the task's action range
    (`env.action_low`, `env.action_high`), as SB3 and CleanRL clip to Gymnasium's action space;
    their log-probs are not clipped."""
    return jax.vmap(env.step)(env_state, jnp.clip(actions, env.action_low, env.action_high))
