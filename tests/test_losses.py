"""Worked examples of the Gaussian and the PPO loss, with every number computed by hand."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pi_jax.learners.onpolicy.gaussian import gaussian, sampled_kl
from pi_jax.learners.onpolicy.rollout import SequenceBatch
from pi_jax.learners.ppo.losses import LossSettings, ppo_loss

LOG_2PI = math.log(2 * math.pi)


def test_gaussian_log_prob_and_entropy():
    dist = gaussian(jnp.array([[0.0, 1.0]]), jnp.log(jnp.array([1.0, 2.0])))
    # x one std above the mean in both components: -z^2/2 - log(std) - log(2 pi)/2
    log_prob = dist.log_prob(jnp.array([[1.0, 3.0]]))
    np.testing.assert_allclose(log_prob, [[-0.5 - 0.5 * LOG_2PI, -0.5 - math.log(2) - 0.5 * LOG_2PI]], rtol=1e-6)
    # entropy of N(m, s^2): log(s) + log(2 pi e)/2, whatever the mean
    np.testing.assert_allclose(dist.entropy(), [[0.5 * (LOG_2PI + 1), math.log(2) + 0.5 * (LOG_2PI + 1)]], rtol=1e-6)


def test_gaussian_kl_is_the_closed_form_and_what_fresh_samples_estimate():
    """N(0, 1) -> N(1, 2): log 2 + (1 + 1) / (2 * 4) - 1/2; a tiny change of the std alone; and,
    in two dims with both the mean and the std moved, `sampled_kl` (the (r - 1) - log r
    estimator) on fresh samples of the old Gaussian agrees."""
    one = gaussian(jnp.zeros((1,)), jnp.zeros(1)).kl(gaussian(jnp.ones((1,)), jnp.log(jnp.full(1, 2.0)))).sum()
    assert float(one) == pytest.approx(np.log(2.0) + 0.25 - 0.5, rel=1e-6)
    # A log-std change d alone has a KL of d^2 - 2 d^3 / 3 + ...: kept in float32 (1/2 - 1/2 loses it).
    tiny = gaussian(jnp.zeros((3,)), jnp.zeros(3)).kl(gaussian(jnp.zeros((3,)), jnp.full(3, 1e-4))).sum()
    assert float(tiny) == pytest.approx(3e-8, rel=1e-3)

    old_mean, old_log_std = jnp.array([0.3, -0.2]), jnp.array([-1.0, -0.5])
    new_mean, new_log_std = jnp.array([0.5, -0.1]), jnp.array([-1.2, -0.4])
    samples = old_mean + jnp.exp(old_log_std) * jax.random.normal(jax.random.PRNGKey(3), (200_000, 2))
    old, new = gaussian(old_mean, old_log_std), gaussian(new_mean, new_log_std)
    log_ratio = new.log_prob(samples).sum(-1) - old.log_prob(samples).sum(-1)
    estimate = float(sampled_kl(log_ratio))
    exact = float(old.kl(new).sum())
    assert exact > 0.1 and estimate == pytest.approx(exact, rel=0.02)
    # Each sample's term is (r - 1) - log r >= 0, zero only where the policies agree (r = 1).
    assert float(sampled_kl(jnp.zeros(4))) == 0.0
    # r = 1/2 and r = 2: ((1/2 - 1) + log 2 + (2 - 1) - log 2) / 2 = 1/4.
    assert float(sampled_kl(jnp.log(jnp.array([0.5, 2.0])))) == pytest.approx(0.25, rel=1e-6)


def constant_policy(params, carry, obs, starts):
    """A 'network' whose mean is one parameter, for every step and environment [T, b, 1]."""
    return carry, jnp.broadcast_to(params["mean"], obs.shape[:2] + (1,))


def constant_value(params, obs):
    return jnp.broadcast_to(params["value"], obs.shape[:2])


PARAMS = {"policy": {"mean": jnp.zeros(())}, "log_std": jnp.zeros((1,)), "value": {"value": jnp.ones(())}}
"""Mean 0 and std 1 for every action, value 1 for every state."""


def worked_batch():
    """One step of four environments whose probability ratios are 0.5, 1, 1.5 and 0.5."""
    ratios = np.array([0.5, 1.0, 1.5, 0.5])
    log_prob_now = -0.5 * LOG_2PI  # action 0 under N(0, 1)
    return SequenceBatch(
        carry=(),
        obs=jnp.zeros((1, 4, 3)),
        starts=jnp.zeros((1, 4), bool),
        actions=jnp.zeros((1, 4, 1)),
        log_probs=jnp.asarray([log_prob_now - np.log(ratios)], jnp.float32),
        values=jnp.array([[0.5, 1.0, 2.0, 0.0]]),  # the value estimates when acting
        advantages=jnp.array([[1.0, 1.0, 1.0, -1.0]]),
        returns=jnp.array([[1.5, 1.0, 1.0, 3.0]]),
    ), ratios


def test_ppo_loss_clips_the_ratio_on_both_sides_and_the_value_step():
    config = LossSettings(
        clip_epsilon=0.2, normalize_advantages=False, clip_value_loss=True, value_coef=0.5, entropy_coef=0.01
    )
    batch, ratios = worked_batch()
    loss, diagnostics = ppo_loss(PARAMS, batch, constant_policy, constant_value, config)

    # min(r A, clip(r, 0.8, 1.2) A): 0.5 (r below the range, A > 0: the smaller, unclipped term),
    # 1.0, 1.2 (r above the range: clipped), -0.8 (A < 0: the clipped term is the smaller)
    assert float(diagnostics["policy_loss"]) == pytest.approx(-np.mean([0.5, 1.0, 1.2, -0.8]), rel=1e-6)
    assert float(diagnostics["clip_fraction"]) == 0.75
    assert float(diagnostics["approx_kl"]) == pytest.approx(np.mean((ratios - 1) - np.log(ratios)), rel=1e-5)
    # value 1.0 against returns [1.5, 1, 1, 3]: squared errors [0.25, 0, 0, 4]; moved at most 0.2 from
    # the acting values [0.5, 1, 2, 0]: [0.7, 1, 1.8, 0.2] -> [0.64, 0, 0.64, 7.84]; the larger of each
    assert float(diagnostics["value_loss"]) == pytest.approx(0.5 * np.mean([0.64, 0, 0.64, 7.84]), rel=1e-6)
    assert float(diagnostics["entropy"]) == pytest.approx(0.5 * (LOG_2PI + 1), rel=1e-6)
    expected = -0.475 + 0.5 * 1.14 - 0.01 * 0.5 * (LOG_2PI + 1)
    assert float(loss) == pytest.approx(expected, rel=1e-6)


def test_ppo_loss_without_value_clipping_and_with_normalised_advantages():
    config = LossSettings(
        clip_epsilon=0.2, normalize_advantages=True, clip_value_loss=False, value_coef=0.5, entropy_coef=0.0
    )
    batch, ratios = worked_batch()
    _, diagnostics = ppo_loss(PARAMS, batch, constant_policy, constant_value, config)
    assert float(diagnostics["value_loss"]) == pytest.approx(0.5 * np.mean([0.25, 0, 0, 4]), rel=1e-6)
    advantages = np.array([1.0, 1.0, 1.0, -1.0])
    advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
    surrogate = np.minimum(ratios * advantages, np.clip(ratios, 0.8, 1.2) * advantages)
    assert float(diagnostics["policy_loss"]) == pytest.approx(-surrogate.mean(), rel=1e-5)
