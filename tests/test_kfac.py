"""K-FAC (pi_jax.learners.acktr.kfac) against dense linear algebra: for a linear Gaussian policy its one
block is the exact Fisher, so its step is the exact (damped) natural gradient."""

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pi_jax.learners.acktr import kfac
from pi_jax.learners.onpolicy.gaussian import gaussian
from pi_jax.models import taps

OBS, ACTIONS, SAMPLES = 3, 2, 40_000
LOG_STD = jnp.array([-0.5, 0.3])


@pytest.fixture(scope="module")
def linear_policy():
    """A linear Gaussian policy mean = x W + b, its params, a fixed batch and its exact factors."""
    module = nn.Dense(ACTIONS)
    params = {"policy": {"params": module.init(jax.random.PRNGKey(0), jnp.zeros(OBS))["params"]}}
    x = jax.random.normal(jax.random.PRNGKey(1), (SAMPLES, OBS)) * jnp.array([1.0, 2.0, 0.5]) + 0.3
    a = np.concatenate([np.asarray(x), np.ones((SAMPLES, 1))], axis=1)
    exact = kfac.Factors(jnp.asarray(a.T @ a / SAMPLES), jnp.diag(jnp.exp(-2 * LOG_STD)))  # E[a a^T], Sigma^-1
    return module, params, x, exact


def dense_natural_gradient(factors, grad, damping):
    """(A (x) G + damping I)^-1 vec(grad), with vec the row-major flattening of grad [in + 1, out]."""
    fisher = np.kron(np.asarray(factors.inputs), np.asarray(factors.output_grads))
    solved = np.linalg.solve(fisher + damping * np.eye(fisher.shape[0]), np.asarray(grad).reshape(-1))
    return solved.reshape(grad.shape)


def recorded_factors(module, params, x, key):
    """The factors K-FAC records: the Fisher loss of actions sampled from the policy itself."""
    prefix = ("policy", "params")
    with taps.recording(prefix) as record:
        module.apply(params["policy"], x)
    plan = kfac.blocks(params, list(record.inputs))

    def fisher_loss(perturbations):
        with taps.recording(prefix, perturbations) as record:
            mean = module.apply(params["policy"], x)
        dist = gaussian(mean, LOG_STD)
        sampled = jax.lax.stop_gradient(dist.sample(key))
        return -dist.log_prob(sampled).sum(-1).mean(), record.inputs

    factors = kfac.fisher_factors(fisher_loss, kfac.zero_perturbations(plan, params, record.inputs), plan)
    return plan, factors[prefix]


def test_the_dense_layers_block_is_the_exact_fisher(linear_policy):
    module, params, x, exact = linear_policy
    plan, factors = recorded_factors(module, params, x, jax.random.PRNGKey(2))
    assert plan.of() == {("policy", "params", "kernel"): "kronecker", ("policy", "params", "bias"): "kronecker"}
    np.testing.assert_allclose(factors.inputs, exact.inputs, rtol=1e-5, atol=1e-6)  # no sampling in A
    # G from sampled actions: Sigma^-1 up to sampling error (40,000 samples: a few percent at most)
    np.testing.assert_allclose(factors.output_grads, exact.output_grads, atol=0.05 * float(exact.output_grads.max()))


@pytest.mark.parametrize("damping", [1e-6, 0.01, 1.0])
def test_preconditioning_is_the_damped_natural_gradient(linear_policy, damping):
    _, _, _, exact = linear_policy
    grad = jax.random.normal(jax.random.PRNGKey(3), (OBS + 1, ACTIONS))
    ours = kfac.precondition(kfac._eigen(exact), grad, damping)
    np.testing.assert_allclose(ours, dense_natural_gradient(exact, grad, damping), rtol=2e-4, atol=1e-6)


def test_the_optimiser_steps_along_the_natural_gradient_of_each_leaf(linear_policy):
    module, params, x, exact = linear_policy
    params = {**params, "log_std": LOG_STD}
    plan = kfac.blocks(params, [("policy", "params")], exact_diagonals={("log_std",): 2.0})
    assert plan.of()[("log_std",)] == "diagonal" and plan.plain == ()
    grads = jax.tree.map(lambda p: jnp.full(p.shape, 0.1), params)
    optimiser = kfac.kfac(plan, learning_rate=0.5, momentum=0.0, kl_clip=1e9, damping=1e-3)
    updates, state = optimiser.update(grads, optimiser.init(params), params, factors={("policy", "params"): exact})
    grad = np.concatenate([np.asarray(grads["policy"]["params"]["kernel"]), np.full((1, ACTIONS), 0.1)])
    expected = -0.5 * dense_natural_gradient(exact, grad, 1e-3)
    np.testing.assert_allclose(updates["policy"]["params"]["kernel"], expected[:-1], rtol=2e-4)
    np.testing.assert_allclose(updates["policy"]["params"]["bias"], expected[-1], rtol=2e-4)
    np.testing.assert_allclose(updates["log_std"], -0.5 * 0.1 / (2.0 + 1e-3), rtol=1e-6)
    assert float(state.trust_scale) == 1.0  # a huge bound leaves the step as it is


def test_the_trust_region_puts_the_steps_predicted_kl_at_the_bound(linear_policy):
    _, params, _, exact = linear_policy
    plan = kfac.blocks(params, [("policy", "params")])
    grads = jax.tree.map(lambda p: jnp.full(p.shape, 0.1), params)
    lr, bound = 0.5, 1e-6
    optimiser = kfac.kfac(plan, learning_rate=lr, momentum=0.0, kl_clip=bound, damping=1e-9)
    updates, state = optimiser.update(grads, optimiser.init(params), params, factors={("policy", "params"): exact})
    step = np.concatenate([updates["policy"]["params"]["kernel"], updates["policy"]["params"]["bias"][None]])
    fisher = np.kron(np.asarray(exact.inputs), np.asarray(exact.output_grads))
    predicted_kl = step.reshape(-1) @ fisher @ step.reshape(-1)  # step^T F step, the quadratic KL model
    assert predicted_kl == pytest.approx(bound, rel=1e-3)
    assert 0.0 < float(state.trust_scale) < 1.0


def test_momentum_accumulates_and_the_factors_average(linear_policy):
    _, params, _, exact = linear_policy
    plan = kfac.blocks(params, [("policy", "params")])
    grads = jax.tree.map(jnp.ones_like, params)
    optimiser = kfac.kfac(plan, learning_rate=1.0, momentum=0.9, kl_clip=1e9, damping=1e-3, stats_decay=0.5)
    halved = kfac.Factors(exact.inputs, exact.output_grads * 0.5)
    first, state = optimiser.update(grads, optimiser.init(params), params, factors={("policy", "params"): exact})
    np.testing.assert_allclose(state.factors[0].output_grads, exact.output_grads)  # the first batch's, unbiased
    second, state = optimiser.update(grads, state, params, factors={("policy", "params"): halved})
    np.testing.assert_allclose(state.factors[0].output_grads, 0.75 * exact.output_grads, rtol=1e-6)
    # the second update is 0.9 x the first plus this step, preconditioned with the averaged factors
    running = kfac.Factors(exact.inputs, 0.75 * exact.output_grads)
    this_step = kfac.natural_gradient(plan, (kfac._eigen(running),), grads, 1e-3)
    expected = jax.tree.map(lambda f, s: 0.9 * f - s, first, this_step)
    jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-5), second, expected)


def test_a_layer_applied_twice_is_refused():
    module = nn.Dense(2)
    params = module.init(jax.random.PRNGKey(0), jnp.zeros(3))
    with pytest.raises(ValueError, match="applied twice"), taps.recording():
        module.apply(params, module.apply(params, jnp.ones((1, 3)))[:, :2].repeat(2, axis=1)[:, :3])


def test_the_kl_adaptive_step_size_follows_acktr_conts_rule():
    """Baselines' acktr_cont.py, desired KL 0.002, from 0.03: too high (> 0.004) divides by 1.5,
    too low (< 0.001) multiplies by 1.5, in between keeps it; never past [1e-8, 1]."""
    step, seen = jnp.float32(0.03), []
    for kl in [0.01, 0.0041, 0.004, 0.002, 0.001, 0.0009, 0.0]:
        step = kfac.adapted_step_size(step, kl, 0.002)
        seen.append(float(step))
    expected = [0.02, 0.02 / 1.5, 0.02 / 1.5, 0.02 / 1.5, 0.02 / 1.5, 0.02, 0.03]
    np.testing.assert_allclose(seen, expected, rtol=1e-6)
    assert float(kfac.adapted_step_size(jnp.float32(0.9), 0.0, 0.002)) == 1.0
    assert float(kfac.adapted_step_size(jnp.float32(1.2e-8), 1.0, 0.002)) == np.float32(1e-8)


def test_eigh_under_vmap_is_one_matrix_per_lapack_call_with_the_same_eigenpairs():
    """Vmapped, kfac.eigh runs one matrix per LAPACK call (batched calls deadlocked jaxlib 0.10 and
    are slower on the locked one, docs/xla-hangs.md) and gives what an eigh of each matrix alone
    gives, bit for bit."""
    a = jax.random.normal(jax.random.PRNGKey(0), (2, 3, 40, 40))
    a = a @ jnp.swapaxes(a, -1, -2)
    batched = jax.jit(jax.vmap(jax.vmap(kfac.eigh)))
    calls = [line for line in batched.lower(a).compile().as_text().splitlines() if "lapack_ssyevd" in line]
    assert calls and all("= (f32[40,40]{" in call for call in calls), calls  # one [40, 40] matrix each
    values, vectors = batched(a)
    alone_values, alone_vectors = kfac.eigh(a[1, 2])
    np.testing.assert_array_equal(values[1, 2], alone_values)
    np.testing.assert_array_equal(vectors[1, 2], alone_vectors)
    np.testing.assert_allclose(vectors[1, 2] @ jnp.diag(values[1, 2]) @ vectors[1, 2].T, a[1, 2], rtol=1e-4, atol=1e-3)
