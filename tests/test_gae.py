import numpy as np
import pytest

from pi_jax.learners.onpolicy.gae import compute_gae


def reference_gae(rewards, values, next_values, terminated, truncated, gamma, lam):
    """Plain-Python GAE, one environment column at a time."""
    T, N = rewards.shape
    adv = np.zeros((T, N))
    for n in range(N):
        running = 0.0
        for t in reversed(range(T)):
            bootstrap = 0.0 if terminated[t, n] else next_values[t, n]
            delta = rewards[t, n] + gamma * bootstrap - values[t, n]
            if terminated[t, n] or truncated[t, n]:
                running = delta  # the next step belongs to another episode
            else:
                running = delta + gamma * lam * running
            adv[t, n] = running
    return adv, adv + values


@pytest.mark.parametrize("seed", [0, 1])
def test_gae_matches_python_reference(seed):
    rng = np.random.default_rng(seed)
    T, N = 37, 5
    rewards = rng.normal(size=(T, N)).astype(np.float32)
    values = rng.normal(size=(T, N)).astype(np.float32)
    next_values = rng.normal(size=(T, N)).astype(np.float32)
    ends = rng.random((T, N))
    terminated = ends < 0.1
    truncated = (ends >= 0.1) & (ends < 0.2)
    assert terminated.any() and truncated.any()
    adv, ret = compute_gae(rewards, values, next_values, terminated, truncated, 0.99, 0.95)
    ref_adv, ref_ret = reference_gae(rewards, values, next_values, terminated, truncated, 0.99, 0.95)
    np.testing.assert_allclose(adv, ref_adv, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(ret, ref_ret, rtol=1e-5, atol=1e-5)


def test_truncation_bootstraps_and_termination_does_not():
    # One step, reward 1, V(next) = 10: a time limit keeps gamma * 10, a fall does not.
    ones, zeros, tens = (np.full((1, 1), v, np.float32) for v in (1.0, 0.0, 10.0))
    adv_trunc, _ = compute_gae(ones, zeros, tens, zeros > 0, ones > 0, 0.5, 1.0)
    adv_term, _ = compute_gae(ones, zeros, tens, ones > 0, zeros > 0, 0.5, 1.0)
    assert float(adv_trunc[0, 0]) == pytest.approx(1.0 + 0.5 * 10.0)
    assert float(adv_term[0, 0]) == pytest.approx(1.0)
