"""The seven MJX tasks start, act and score as Gymnasium's v5 tasks: resets draw Gymnasium's
initial-state distribution, the spaces and time limits are Gymnasium's, and a policy scores in
Gymnasium itself what it scores in MJX (test_gymnasium_steps.py: one step against Gymnasium)."""

from __future__ import annotations

import gymnasium
import jax
import numpy as np
import pytest
from conftest import trained_env

from pi_jax import config as config_lib
from pi_jax.config import GYMNASIUM_TASKS
from pi_jax.tasks.envs import Env

pytestmark = pytest.mark.slow  # one MJX program per task


@pytest.mark.parametrize("task_id", GYMNASIUM_TASKS)
def test_reset_draws_gymnasiums_initial_state_distribution(task_id):
    n = 400
    env = gymnasium.make(task_id)
    ours = jax.jit(jax.vmap(trained_env(task_id).brax_env.reset))(jax.random.split(jax.random.PRNGKey(0), n))
    theirs = []
    for seed in range(n):
        obs, _ = env.reset(seed=seed)
        data = env.unwrapped.data
        theirs.append((obs, np.concatenate([data.qpos, data.qvel])))
    for got, expected in zip(
        (np.asarray(ours.obs), np.concatenate([ours.pipeline_state.qpos, ours.pipeline_state.qvel], axis=1)),
        (np.array([t[0] for t in theirs]), np.array([t[1] for t in theirs])),
    ):
        mean, spread = expected.mean(axis=0), expected.std(axis=0)
        # means within 5 standard errors (plus float32 rounding: Humanoid's constant inertias of
        # about 5 differ by 1.5e-5), spreads within 20% (400 draws)
        assert np.all(np.abs(got.mean(axis=0) - mean) <= 5 * spread / np.sqrt(n) + 1e-5 * (1 + np.abs(mean)))
        assert np.all(np.abs(got.std(axis=0) - spread) <= 0.2 * spread + 1e-5 * (1 + np.abs(mean)))


@pytest.mark.parametrize("task_id", GYMNASIUM_TASKS)
def test_spaces_and_time_limit_are_gymnasiums(task_id):
    theirs = gymnasium.make(task_id)
    ours = Env(task_id)
    assert ours.observation_size == theirs.observation_space.shape[0]
    assert ours.action_size == theirs.action_space.shape[0]
    np.testing.assert_array_equal(ours.action_low, theirs.action_space.low)
    np.testing.assert_array_equal(ours.action_high, theirs.action_space.high)
    assert ours.episode_length == theirs.spec.max_episode_steps
    assert float(ours.brax_env.dt) == pytest.approx(theirs.unwrapped.dt)


def test_a_policy_scores_in_gymnasium_what_it_scores_in_mjx():
    """`evaluate --gymnasium`'s rollout: a deterministic (untrained) PI policy on Hopper-v5 gets
    the same returns in Gymnasium as in the MJX task (it falls within about 100 steps, before
    float32 and float64 trajectories part; the reset noise draws differ, hence the margin)."""
    from pi_jax.evaluation.episodes import episode_returns
    from pi_jax.evaluation.gymnasium_transfer import policy_returns
    from pi_jax.evaluation.policy import Policy, branch_weights
    from pi_jax.models.networks import init_policy, make_policy

    config = config_lib.load("paper").replace(env="Hopper-v5", seeds=1)
    env = trained_env("Hopper-v5")
    module = make_policy(config, env.action_size)
    params = {"policy": init_policy(module, jax.random.PRNGKey(3), env.observation_size)}
    params["log_std"] = jax.numpy.zeros(env.action_size)
    from brax.training.acme import running_statistics, specs

    obs_stats = running_statistics.init_state(specs.Array((env.observation_size,), np.float32))
    tree = {"params": params, "obs_stats": obs_stats}
    weights = branch_weights("pi", "all")
    mjx_returns = jax.jit(
        lambda key: episode_returns(env, module, config, tree, weights, key, episodes=16, deterministic=True)
    )(jax.random.PRNGKey(0))
    gym_returns = policy_returns(Policy(config, params, obs_stats), "Hopper-v5", episodes=16, seed=0)
    assert float(np.mean(mjx_returns)) == pytest.approx(float(np.mean(gym_returns)), rel=0.1)
