"""Full episodes of saved policies in one compiled program, branch by branch.

`evaluate` runs N episodes per seed (seeds and episodes vmapped) and returns what
`python -m pi_jax.evaluate` prints and writes to eval.json; the branch is a traced input (its
weights), so every branch of a `pi` policy reuses the same compiled program. `play_episodes`
is one seed's episodes, with an optional record of every state (for videos).
"""

from __future__ import annotations

import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from pi_jax.evaluation.policy import branch_choices, branch_weights, check_branch, load_seeds
from pi_jax.learners.acting import normalize_observations, policy_mean, step_envs, weighted_mean
from pi_jax.learners.onpolicy.gaussian import gaussian
from pi_jax.models.networks import make_policy
from pi_jax.run.metrics import over_seeds
from pi_jax.tasks.envs import Env

EVALUATION_KEY = 10_000
"""Seed s's evaluation episodes draw from fold_in(PRNGKey(EVALUATION_KEY), s): not its training keys."""


def evaluation_keys(seeds) -> jax.Array:
    """[S, 2] the evaluation key of each seed number in `seeds`."""
    return jax.vmap(lambda s: jax.random.fold_in(jax.random.PRNGKey(EVALUATION_KEY), s))(np.asarray(seeds))


def reset_states(env, key: jax.Array, episodes: int):
    """The env states [episodes] that a seed's evaluation episodes start from, under its `key`."""
    reset_key, _ = jax.random.split(key)
    return jax.vmap(env.reset)(jax.random.split(reset_key, episodes))


def episode_returns(env, module, config, tree, weights, key, episodes: int, deterministic: bool):
    """Returns [episodes] of one seed: full episodes from fresh resets, no auto-reset counted."""
    return play_episodes(env, module, config, tree, weights, key, episodes, deterministic)[0]


def play_episodes(env, module, config, tree, weights, key, episodes: int, deterministic: bool, record=None):
    """One seed's `episodes` full episodes from fresh resets, side by side for
    `env.episode_length` steps, each counted until its first end (no auto-reset counted).

    Returns (returns [episodes], trace): `trace` holds, for every step t the policy acted at,
    `record(brax_state)` of the state it saw [T, episodes, ...] (None without `record`), the
    step's reward [T, episodes] and whether the episode was still running then [T, episodes].
    """
    _, act_key = jax.random.split(key)
    state = reset_states(env, key, episodes)
    params, obs_stats = tree["params"], tree["obs_stats"]
    apply = functools.partial(weighted_mean, module, weights=weights)

    def step(carry, step_key):
        env_state, policy_carry, alive, total, first = carry
        seen = None if record is None else jax.vmap(record)(env_state.core)
        obs = normalize_observations(env_state.obs, obs_stats, config.normalize_observations)
        policy_carry, mean = policy_mean(apply, params["policy"], policy_carry, obs, jnp.full((episodes,), first))
        action = mean if deterministic else gaussian(mean, params["log_std"]).sample(step_key)
        env_state, info = step_envs(env, env_state, action)
        trace = {"record": seen, "reward": info.reward, "running": alive}
        total = total + jnp.where(alive, info.reward, 0.0)
        alive = alive & ~info.done
        return (env_state, policy_carry, alive, total, False), trace

    init = (state, module.initial_carry((episodes,)), jnp.ones(episodes, bool), jnp.zeros(episodes), True)
    (_, _, _, total, _), trace = jax.lax.scan(step, init, jax.random.split(act_key, env.episode_length))
    return total, trace


def build_evaluator(config, action_size: int, episodes: int, deterministic: bool):
    """jit(vmap over seeds) of `episode_returns`: (tree [S], weights, keys [S]) -> [S, episodes]."""
    env = Env.from_config(config)
    module = make_policy(config, action_size)
    one_seed = functools.partial(episode_returns, env, module, config, episodes=episodes, deterministic=deterministic)
    return jax.jit(jax.vmap(one_seed, in_axes=(0, None, 0)))


def evaluate(
    run_dir,
    episodes: int = 10,
    branch: str = "all",
    seed: int | None = None,
    deterministic: bool = True,
    step: int | None = None,
) -> dict[str, Any]:
    """Evaluates the run's saved policies; returns the eval.json content (not written)."""
    config, step, tree = load_seeds(run_dir, step)
    check_branch(config.policy, branch)
    seeds = config.seed_numbers
    if seed is not None:
        index = config.seed_index(seed)
        seeds = [seed]
        tree = jax.tree.map(lambda x: x[index : index + 1], tree)
    evaluator = build_evaluator(config, int(tree["params"]["log_std"].shape[-1]), episodes, deterministic)
    keys = evaluation_keys(seeds)
    branches = list(branch_choices(config.policy)) if branch == "all" else [branch]
    results = {}
    for name in branches:
        returns = np.asarray(evaluator(tree, branch_weights(config.policy, name), keys))
        means = returns.mean(axis=1)
        per_seed = {str(s): {"mean": float(m), "std": float(r.std())} for s, m, r in zip(seeds, means, returns)}
        results[name] = over_seeds(per_seed, means.dtype)
    return {
        "env": config.env,
        "physics": config.physics or f"brax/{config.backend}",
        "policy": config.policy,
        "checkpoint_update": step,
        "env_steps_per_seed": step * config.steps_per_update,
        "episodes_per_seed": episodes,
        "deterministic": deterministic,
        "seeds": seeds,
        "branches": results,
    }
