"""The per-update diagnostics (pi_jax.learners.onpolicy.diagnostics) against hand computations on a
real PI policy: each branch's gradient and update norms, the change of its output, the KL after."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pi_jax import config as config_lib
from pi_jax.learners.onpolicy import diagnostics
from pi_jax.learners.onpolicy.gaussian import gaussian
from pi_jax.learners.onpolicy.rollout import SequenceBatch
from pi_jax.models.networks import init_policy, make_policy
from pi_jax.run.directory import DIAGNOSTIC_COLUMNS, METRIC_COLUMNS

T, N, OBS, ACT = 6, 3, 5, 2


@pytest.fixture(scope="module")
def pi():
    config = config_lib.load("tiny")
    policy = make_policy(config, ACT)
    params = {
        "policy": init_policy(policy, jax.random.PRNGKey(0), OBS),
        "log_std": jnp.full((ACT,), -0.5),
        "value": {"params": {"w": jnp.ones((3,))}},
    }
    keys = jax.random.split(jax.random.PRNGKey(1), 2)
    obs = jax.random.normal(keys[0], (T, N, OBS))
    starts = jnp.zeros((T, N), bool).at[0].set(True)
    carry = policy.initial_carry((N,))
    _, mean = policy.apply(params["policy"], carry, obs, starts)
    actions = mean + jnp.exp(params["log_std"]) * jax.random.normal(keys[1], mean.shape)
    log_probs = gaussian(mean, params["log_std"]).log_prob(actions).sum(-1)
    zeros = jnp.zeros((T, N))
    data = SequenceBatch(carry, obs, starts, actions, log_probs, zeros, zeros, zeros)
    return policy, params, data


def test_the_columns_are_the_run_directorys():
    assert diagnostics.COLUMNS == DIAGNOSTIC_COLUMNS and set(DIAGNOSTIC_COLUMNS) <= set(METRIC_COLUMNS)


def test_group_norms_add_up_each_branch_and_leave_a_missing_one_empty():
    tree = {
        "policy": {"params": {"branch_modules_mlp": {"a": jnp.full((2, 2), 1.0), "b": jnp.full((3,), 2.0)}}},
        "value": {"params": {"w": jnp.array([3.0, 4.0])}},
        "log_std": jnp.array([-1.0]),
    }
    norms = diagnostics.group_norms(tree, "grad_norm")
    assert float(norms["grad_norm_nonlinear"]) == pytest.approx(np.sqrt(4 * 1.0 + 3 * 4.0))  # MLP's one branch
    assert float(norms["grad_norm_value"]) == pytest.approx(5.0)
    assert float(norms["grad_norm_log_std"]) == pytest.approx(1.0)
    assert np.isnan(norms["grad_norm_linear"]) and np.isnan(norms["grad_norm_lstm"])


def test_an_update_of_the_linear_branch_alone_moves_only_its_output(pi):
    """The linear branch is obs @ W + b: a change dW moves the action mean by obs @ dW, and no
    other branch; the KL after is the estimator's on the rollout's own actions."""
    policy, before, data = pi
    delta = 0.1 * jax.random.normal(jax.random.PRNGKey(2), (OBS, ACT))
    after = jax.tree.map(lambda x: x, before)
    linear = after["policy"]["params"]["branch_modules_linear"]
    after["policy"]["params"]["branch_modules_linear"] = {**linear, "kernel": linear["kernel"] + delta}
    got = diagnostics.update_diagnostics(before, after, data, policy.apply)

    assert float(got["update_norm_linear"]) == pytest.approx(float(jnp.linalg.norm(delta)), rel=1e-6)
    for group in ("nonlinear", "lstm", "value", "log_std"):
        assert float(got[f"update_norm_{group}"]) == 0.0
    assert float(got["action_change_linear"]) == pytest.approx(
        float(jnp.sqrt(jnp.mean((data.obs @ delta) ** 2))), rel=1e-5
    )
    assert float(got["action_change_nonlinear"]) == 0.0 and float(got["action_change_lstm"]) == 0.0

    _, mean = policy.apply(after["policy"], data.carry, data.obs, data.starts)
    log_ratio = gaussian(mean, after["log_std"]).log_prob(data.actions).sum(-1) - data.log_probs
    expected = np.mean(np.exp(log_ratio) - 1 - log_ratio)
    assert float(got["final_kl"]) == pytest.approx(float(expected), rel=1e-5) and expected > 0
    # The std is unchanged, so the closed form is the mean shift's: sum over dims of d^2 / (2 s^2).
    shift = (data.obs @ delta) * jnp.exp(-before["log_std"])
    assert float(got["exact_kl"]) == pytest.approx(float(jnp.mean(jnp.sum(shift**2, -1)) / 2), rel=1e-5)
    unchanged = diagnostics.update_diagnostics(before, before, data, policy.apply)
    assert float(unchanged["final_kl"]) == pytest.approx(0.0, abs=1e-7)
    assert float(unchanged["exact_kl"]) == pytest.approx(0.0, abs=1e-7)
