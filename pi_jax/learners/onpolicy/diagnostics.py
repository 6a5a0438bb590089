"""What one update did to a summed policy, branch by branch: the diagnostics columns of metrics.csv.

The parameters fall into the GROUPS of pi_jax.learners.onpolicy.param_groups: the policy's
branches (`linear`, `nonlinear`, `lstm`), the `value` network and `log_std`. Per update, for each
seed:

    grad_norm_<group>       ||g|| of the group's part of the loss gradient (before clipping),
                            mean over the update's gradient steps
    update_norm_<group>     ||theta_after - theta_before|| over the whole update
    action_change_<branch>  RMS over the rollout of the branch's output (its share of the action
                            mean) after the update minus before, for linear, nonlinear and lstm
    final_kl                KL(old || new) over the whole rollout once the update is done, by the
                            same (r - 1) - log r estimator as `approx_kl` (which PPO averages
                            over its minibatch steps, each measured before the step)
    exact_kl                KL(old || new) of the two Gaussians in closed form at each of the
                            rollout's observations, mean over them: how far the policy moved
    kl_past_target          the fraction of gradient steps taken when the minibatch's KL already
                            exceeded KL_TARGET (a common PPO target, e.g. Stable-Baselines3's)
    steps_taken             the fraction of the update's gradient steps taken (PPO with
                            `target_kl` stops early; 1 otherwise)

A group that the policy lacks is NaN (an empty cell in metrics.csv).

`final_kl` and `approx_kl` are read at the very actions the update learned from. An update that
raises the probability of those particular samples (it fits their noise as well as their
advantages) scores higher there than on fresh actions, so they can exceed `exact_kl`, which does
not depend on the sampled actions; their ratio measures how much of the update's KL is that fit.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from pi_jax.learners.onpolicy.gaussian import gaussian, sampled_kl
from pi_jax.learners.onpolicy.param_groups import BRANCH_GROUPS, GROUPS, split_groups
from pi_jax.learners.onpolicy.rollout import SequenceBatch

ACTION_GROUPS = ("linear", "nonlinear", "lstm")
KL_TARGET = 0.02

COLUMNS = (
    *(f"grad_norm_{group}" for group in GROUPS),
    *(f"update_norm_{group}" for group in GROUPS),
    *(f"action_change_{group}" for group in ACTION_GROUPS),
    "final_kl",
    "exact_kl",
    "kl_past_target",
    "steps_taken",
)


def _norm(trees: list) -> jax.Array:
    leaves = jax.tree.leaves(trees)
    if not leaves:
        return jnp.float32(jnp.nan)
    return jnp.sqrt(sum(jnp.sum(jnp.square(leaf)) for leaf in leaves))


def group_norms(tree: dict, name: str) -> dict[str, jax.Array]:
    """{`name`_<group>: L2 norm} of a tree shaped like the params ({"policy", "log_std", "value"}):
    gradients, or parameter changes."""
    parts = split_groups(tree)
    return {f"{name}_{group}": _norm(trees) for group, trees in parts.items()}


def branch_outputs(params: dict, data: SequenceBatch, policy_apply) -> dict[str, jax.Array]:
    """{group: [T, N, action_size]} each branch's output over the rollout `data`."""
    _, outputs = policy_apply(params["policy"], data.carry, data.obs, data.starts, method="branches")
    return {BRANCH_GROUPS[name]: out for name, out in outputs.items()}


def update_diagnostics(before: dict, after: dict, data: SequenceBatch, policy_apply) -> dict[str, jax.Array]:
    """update_norm_*, action_change_*, final_kl and exact_kl of the update from params `before`
    to `after` on the rollout `data` [T, N, ...] it learned from (two passes of the policy over it)."""
    outputs_before = branch_outputs(before, data, policy_apply)
    outputs_after = branch_outputs(after, data, policy_apply)
    change = jax.tree.map(jnp.subtract, after, before)
    action_change = {
        f"action_change_{group}": (
            jnp.sqrt(jnp.mean(jnp.square(outputs_after[group] - outputs_before[group])))
            if group in outputs_after
            else jnp.float32(jnp.nan)
        )
        for group in ACTION_GROUPS
    }
    mean_before, mean_after = sum(outputs_before.values()), sum(outputs_after.values())
    log_ratio = gaussian(mean_after, after["log_std"]).log_prob(data.actions).sum(-1) - data.log_probs
    old, new = gaussian(mean_before, before["log_std"]), gaussian(mean_after, after["log_std"])
    kls = {"final_kl": sampled_kl(log_ratio), "exact_kl": old.kl(new).sum(-1).mean()}
    return {**group_norms(change, "update_norm"), **action_change, **kls}
