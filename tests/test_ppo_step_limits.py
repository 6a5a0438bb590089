"""PPO's two bounds on how far one update moves the policy, on a real rollout of the tiny preset:
`target_kl` (the update's steps stop once a minibatch's KL passes 1.5 x target_kl) and
`lstm_learning_rate_scale` (the recurrent branch's Adam step, a multiple of the others')."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pi_jax import config as config_lib
from pi_jax.config import ConfigError
from pi_jax.learners.onpolicy.param_groups import group_mask
from pi_jax.learners.ppo.trainer import PPOTrainer, minibatch_order, sequences
from pi_jax.tasks.envs import Env


@pytest.fixture(scope="module")
def rollout():
    """The tiny preset's config, its env, and one seed's state and rollout (2 epochs x 2 minibatches)."""
    config = config_lib.load("tiny")
    env = Env.from_config(config)
    trainer = PPOTrainer(config, env)
    state = jax.jit(trainer.init)(jax.random.PRNGKey(0))
    state, data, epoch_key, _ = jax.jit(trainer.collect)(state)
    return config, env, state, data, epoch_key


def learn(rollout, **changes):
    config, env, state, data, epoch_key = rollout
    trainer = PPOTrainer(config.replace(**changes), env)
    return jax.jit(trainer.learn)(state, data, epoch_key), trainer


def test_a_target_kl_never_reached_takes_every_step(rollout):
    """The same steps as without a target (to float32 rounding: the select is compiled in)."""
    (plain, plain_metrics), _ = learn(rollout)
    (far, far_metrics), _ = learn(rollout, target_kl=1e9)
    for a, b in zip(jax.tree.leaves((plain.params, plain.opt_state)), jax.tree.leaves((far.params, far.opt_state))):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-8)
    assert float(plain_metrics["steps_taken"]) == 1.0 and float(far_metrics["steps_taken"]) == 1.0


def test_past_the_target_kl_no_step_is_taken(rollout):
    """The first step starts at the rollout's own policy (KL exactly 0), so it is taken; after it
    every minibatch's KL exceeds a target of 1e-12, so none of the other three is, and Adam's state
    stays at one step."""
    config, env, state, data, epoch_key = rollout
    (stopped, metrics), trainer = learn(rollout, target_kl=1e-12)
    assert float(metrics["steps_taken"]) == 0.25

    first_minibatch = sequences(data, minibatch_order(jax.random.split(epoch_key, config.num_epochs)[0], config)[0])
    (params, opt_state, _), _ = jax.jit(trainer._minibatch_step)(
        (state.params, state.opt_state, jnp.bool_(False)), first_minibatch
    )
    for a, b in zip(jax.tree.leaves((stopped.params, stopped.opt_state)), jax.tree.leaves((params, opt_state))):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-8)  # one step, to float32 rounding
    assert int(stopped.opt_state[1][0].count) == 1
    moved = jax.tree.leaves(jax.tree.map(lambda a, b: float(jnp.abs(a - b).max()), stopped.params, state.params))
    assert max(moved) > 1e-4


def test_group_mask_marks_the_lstm_branch_and_nothing_else(rollout):
    params = rollout[2].params
    mask = group_mask(params, "lstm")
    for module, subtree in mask["policy"]["params"].items():
        assert set(jax.tree.leaves(subtree)) == {module == "branch_modules_lstm"}
    assert mask["log_std"] is False and set(jax.tree.leaves(mask["value"])) == {False}


@pytest.mark.parametrize("policy", ["pi", "mlp"])
def test_the_lstm_step_scale_scales_the_lstm_branch_alone(rollout, policy):
    """Adam's step for the LSTM branch's weights is 0.25 x the unscaled one; every other weight's
    step is the unscaled one, bit for bit (for `mlp`, which has no LSTM, all of them)."""
    config, env = rollout[:2]
    plain = PPOTrainer(config.replace(policy=policy), env)
    scaled = PPOTrainer(config.replace(policy=policy, lstm_learning_rate_scale=0.25), env)
    params = plain.init_params(jax.random.PRNGKey(1))
    grads = jax.tree.map(lambda x: jax.random.normal(jax.random.PRNGKey(2), x.shape), params)
    plain_step, _ = plain.optimizer.update(grads, plain.optimizer.init(params), params)
    scaled_step, _ = scaled.optimizer.update(grads, scaled.optimizer.init(params), params)
    mask = group_mask(params, "lstm")
    assert any(jax.tree.leaves(mask)) == (policy == "pi")
    if policy == "mlp":  # no branch to scale: plain Adam, its state too
        assert jax.tree.structure(scaled.optimizer.init(params)) == jax.tree.structure(plain.optimizer.init(params))
    for is_lstm, a, b in zip(jax.tree.leaves(mask), jax.tree.leaves(plain_step), jax.tree.leaves(scaled_step)):
        if is_lstm:
            np.testing.assert_allclose(b, 0.25 * a, rtol=1e-6)
        else:
            np.testing.assert_array_equal(b, a)


@pytest.mark.parametrize(
    "values, message",
    [
        (dict(target_kl=0.0), "target_kl must be positive (or null), got 0.0"),
        (dict(target_kl=0.02, algorithm="acktr"), "target_kl stops PPO's epochs early; it needs algorithm: ppo"),
        (dict(lstm_learning_rate_scale=-1.0), "lstm_learning_rate_scale must be positive, got -1.0"),
        (dict(lstm_learning_rate_scale=0.1, algorithm="acktr"), "it needs algorithm: ppo"),
    ],
)
def test_bad_step_limits_are_one_line_errors(values, message):
    with pytest.raises(ConfigError) as info:
        config_lib.from_dict(values)
    assert message in str(info.value) and "\n" not in str(info.value)
