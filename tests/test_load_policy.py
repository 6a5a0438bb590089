"""pi_jax.load_policy: a saved policy acts as the trained network did, branch by branch, for
every policy, from any checkpoint; bad requests are clear errors."""

import shutil

import jax
import numpy as np
import pytest
from conftest import error_line

import pi_jax
from pi_jax.config import ConfigError
from pi_jax.errors import UserError

pytestmark = pytest.mark.slow  # trains the tiny config


@pytest.mark.parametrize("policy_branch", ["all", "linear", "nonlinear", "lstm"])
def test_load_policy_acts_like_the_trained_network(tiny_run, policy_branch):
    from pi_jax.evaluation.policy import branch_weights
    from pi_jax.learners.acting import normalize_observations, weighted_mean

    run_dir, state, _ = tiny_run
    policy = pi_jax.load_policy(run_dir, seed=2, branch=policy_branch)
    assert policy.step == 4
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(3, policy.observation_size)).astype(np.float32)
    # Reference: the training state's own params and statistics for seed 2.
    params = jax.tree.map(lambda x: x[1], state.params)
    stats = jax.tree.map(lambda x: x[1], state.obs_stats)
    carry, ref_carry = policy.initial_carry(), policy.module.initial_carry((1,))
    for t in range(3):
        action, carry = policy(obs[t], carry)
        norm = normalize_observations(obs[t][None], stats)
        ref_carry, ref = weighted_mean(
            policy.module,
            params["policy"],
            ref_carry,
            norm[None],
            np.zeros((1, 1), bool),
            branch_weights("pi", policy_branch),
        )
        np.testing.assert_allclose(action, ref[0, 0], rtol=1e-5, atol=1e-6)


def test_pi_branch_actions_sum_to_the_whole_action(tiny_run):
    run_dir, _, _ = tiny_run
    obs = np.random.default_rng(1).normal(size=(5, 4)).astype(np.float32)
    actions = {}
    for branch in ("all", "linear", "nonlinear", "lstm"):
        policy = pi_jax.load_policy(run_dir, seed=1, branch=branch)
        actions[branch], _ = policy.batch(obs, policy.initial_carry(5))
    np.testing.assert_allclose(
        actions["all"], actions["linear"] + actions["nonlinear"] + actions["lstm"], rtol=1e-5, atol=1e-6
    )
    assert np.abs(actions["lstm"]).max() > 0


def test_load_policy_from_one_checkpoint_step(tiny_run, resumed_run):
    resumed_dir, _, _ = resumed_run
    at_2 = pi_jax.load_policy(resumed_dir / "checkpoints" / "2")
    at_4 = pi_jax.load_policy(resumed_dir, step=4)
    assert (at_2.step, at_4.step) == (2, 4)
    diff = jax.tree.map(lambda a, b: float(np.abs(a - b).max()), at_2.params, at_4.params)
    assert max(jax.tree.leaves(diff)) > 0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"seed": 3}, "seed 3 is not in this run; it has seeds 1 to 2"),
        ({"step": 7}, "no checkpoint for update 7"),
        ({"branch": "integral"}, "branch 'integral' is not available for policy 'pi'"),
    ],
)
def test_load_policy_bad_requests(tiny_run, kwargs, message):
    with pytest.raises(UserError, match=message):
        pi_jax.load_policy(tiny_run[0], **kwargs)


@pytest.mark.parametrize("policy_name", ["mlp", "scn", "linear", "nonlinear", "lstm"])
def test_save_then_load_gives_the_same_actions_for_every_policy(tiny_config, tmp_path, policy_name):
    """(`pi` is covered above on a trained run.) Perturbed params and stats, saved and loaded."""
    from pi_jax.learners.acting import normalize_observations
    from pi_jax.run import checkpoints
    from pi_jax.run.experiment import build_program, seed_keys

    config = tiny_config.replace(policy=policy_name)
    program = build_program(config)
    state = program.init(seed_keys(config.seeds))
    bump = lambda tree: jax.tree.map(lambda p: p + 0.1 * np.cos(np.arange(p.size).reshape(p.shape)), tree)  # noqa: E731
    state = state.replace(params=bump(state.params), obs_stats=state.obs_stats.replace(mean=state.obs_stats.mean + 0.5))
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "config.yaml").write_text(__import__("yaml").safe_dump(config.to_dict()))
    manager = checkpoints.open_manager(run_dir)
    env = program.trainer.env
    checkpoints.save(manager, state, config, env.observation_size, env.action_size)
    manager.close()

    policy = pi_jax.load_policy(run_dir, seed=2)
    obs = np.random.default_rng(2).normal(size=(6, env.observation_size)).astype(np.float32)
    actions, _ = policy.batch(obs, policy.initial_carry(6))
    module = program.trainer.policy
    params = jax.tree.map(lambda x: x[1], state.params)
    stats = jax.tree.map(lambda x: x[1], state.obs_stats)
    _, expected = module.apply(
        params["policy"], module.initial_carry((6,)), normalize_observations(obs, stats)[None], np.zeros((1, 6), bool)
    )
    np.testing.assert_allclose(actions, expected[0], rtol=1e-5, atol=1e-6)
    with pytest.raises(ConfigError, match=f"branch 'lstm' is not available for policy '{policy_name}'"):
        pi_jax.load_policy(run_dir, branch="lstm")


def test_a_damaged_checkpoint_names_the_newest_readable_one(copy_of_run, capsys):
    from pi_jax.evaluate import main as evaluate_main

    shutil.rmtree(copy_of_run / "checkpoints" / "4" / "policy")  # what load_policy reads of it
    hint = "the newest older checkpoint that reads back whole is update 2 (step=2, or --step 2)"
    with pytest.raises(UserError, match="checkpoints/4 cannot be read") as info:
        pi_jax.load_policy(copy_of_run)
    assert hint in str(info.value)
    assert hint in error_line(evaluate_main, [str(copy_of_run)], capsys)
    assert pi_jax.load_policy(copy_of_run, step=2).step == 2
