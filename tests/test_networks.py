import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pi_jax.config import BRANCH_KEYS, POLICIES, Config, key_shapes
from pi_jax.models.networks import POLICY_BRANCHES, make_policy, make_value, param_count

OBS, ACT, T, B = 11, 3, 6, 4


def dense(n_in, n_out, bias=True):
    return n_in * n_out + (n_out if bias else 0)


def mlp(n_in, hidden, n_out, out_bias=True):
    sizes = [n_in, *hidden]
    return sum(dense(a, b) for a, b in zip(sizes, sizes[1:])) + dense(sizes[-1], n_out, out_bias)


def lstm_branch(n_in, hidden, layers, head):
    # OptimizedLSTMCell: 4 gates; input kernels without bias, hidden kernels with bias.
    cells = sum(
        4 * (dense(n_in if layer == 0 else hidden, hidden, False) + dense(hidden, hidden)) for layer in range(layers)
    )
    return cells + mlp(hidden, [head], ACT)


EXPECTED_PARAMS = {
    "pi": dense(OBS, ACT) + mlp(OBS, [16, 16], ACT) + lstm_branch(OBS, 64, 1, 64),
    "mlp": mlp(OBS, [64, 64], ACT),
    "scn": dense(OBS, ACT) + mlp(OBS, [64, 64], ACT, out_bias=False),
    "linear": dense(OBS, ACT),
    "nonlinear": mlp(OBS, [16, 16], ACT),
    "lstm": lstm_branch(OBS, 64, 1, 64),
}


def init(policy_name, **overrides):
    module = make_policy(Config(policy=policy_name, **overrides), ACT)
    carry = module.initial_carry((B,))
    obs = jax.random.normal(jax.random.PRNGKey(1), (T, B, OBS))
    starts = jnp.zeros((T, B), bool).at[0].set(True)
    params = module.init(jax.random.PRNGKey(0), carry, obs, starts)
    return module, params, carry, obs, starts


@pytest.mark.slow
@pytest.mark.parametrize("policy_name", POLICIES)
def test_shapes_and_parameter_counts(policy_name):
    module, params, carry, obs, starts = init(policy_name)
    new_carry, mean = module.apply(params, carry, obs, starts)
    assert mean.shape == (T, B, ACT)
    assert jax.tree.map(jnp.shape, new_carry) == jax.tree.map(jnp.shape, carry)
    assert param_count(params) == EXPECTED_PARAMS[policy_name]
    assert module.is_recurrent == ("lstm" in POLICY_BRANCHES[policy_name])


def test_pi_parameter_count_for_hopper_is_24362():
    _, params, *_ = init("pi")
    assert param_count(params) == 24362


@pytest.mark.slow
def test_lstm_size_and_layers_are_configurable():
    _, params, *_ = init("pi", lstm_hidden_size=128, lstm_layers=2)
    expected = dense(OBS, ACT) + mlp(OBS, [16, 16], ACT) + lstm_branch(OBS, 128, 2, 64)
    assert param_count(params) == expected


def test_value_network_is_three_layers_with_one_output():
    value = make_value(Config())
    params = value.init(jax.random.PRNGKey(0), jnp.zeros((OBS,)))
    out = value.apply(params, jnp.ones((T, B, OBS)))
    assert out.shape == (T, B)
    assert len(params["params"]["MLP_0"]) == 3
    assert param_count(params) == mlp(OBS, [64, 64], 1)


@pytest.mark.slow
@pytest.mark.parametrize("policy_name", ["pi", "scn"])
def test_policy_is_the_sum_of_its_branches(policy_name):
    module, params, carry, obs, starts = init(policy_name)
    # Perturb params so that no branch is near zero.
    params = jax.tree.map(lambda p: p + 0.3 * jnp.sin(jnp.arange(p.size).reshape(p.shape)), params)
    _, mean = module.apply(params, carry, obs, starts)
    _, branches = module.apply(params, carry, obs, starts, method="branches")
    assert set(branches) == set(POLICY_BRANCHES[policy_name])
    assert all(float(jnp.abs(b).max()) > 1e-3 for b in branches.values())
    np.testing.assert_allclose(mean, sum(branches.values()), rtol=1e-6, atol=1e-6)


def test_lstm_carry_resets_at_episode_start():
    module, params, carry, obs, starts = init("lstm")
    params = jax.tree.map(lambda p: p + 0.3 * jnp.cos(jnp.arange(p.size).reshape(p.shape)), params)
    # Episode boundary at t = 3 in every sequence: steps 0..2 are the previous episode.
    starts = jnp.zeros((T, B), bool).at[0].set(True).at[3].set(True)
    other_past = obs.at[:3].set(-5.0 * obs[:3])
    _, mean = module.apply(params, carry, obs, starts)
    _, mean_other = module.apply(params, carry, other_past, starts)
    assert float(jnp.abs(mean[:3] - mean_other[:3]).max()) > 1e-4  # the past does matter...
    np.testing.assert_allclose(mean[3:], mean_other[3:], rtol=1e-6, atol=1e-6)  # ...not across a reset
    # A carry coming from outside is also discarded at a start.
    _, from_random_carry = module.apply(params, jax.tree.map(lambda c: c + 1.0, carry), obs, starts)
    np.testing.assert_allclose(mean, from_random_carry, rtol=1e-6, atol=1e-6)


def test_stepping_one_at_a_time_equals_the_whole_sequence():
    module, params, carry, obs, starts = init("pi")
    starts = starts.at[4].set(True)
    _, whole = module.apply(params, carry, obs, starts)
    steps = []
    for t in range(T):
        carry, mean = module.apply(params, carry, obs[t : t + 1], starts[t : t + 1])
        steps.append(mean[0])
    np.testing.assert_allclose(whole, jnp.stack(steps), rtol=1e-5, atol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("loops", ["kernel", "xla"])
@pytest.mark.parametrize("layers", [1, 2])
def test_fused_lstm_equals_the_scanned_cell_in_outputs_and_gradients(layers, loops, monkeypatch, request):
    """The hand-written backward pass (pi_jax.models.lstm) against JAX's autodiff of nn.OptimizedLSTMCell,
    with the LSTM's loops in the CPU kernel where it builds ("kernel") and as XLA loops."""
    from pi_jax.models import lstm_path
    from pi_jax.models.networks import BranchPolicy

    monkeypatch.setenv("PI_JAX_LSTM_KERNEL", loops)
    lstm_path.forget()
    request.addfinalizer(lstm_path.forget)  # later tests choose again

    fused = BranchPolicy(POLICY_BRANCHES["pi"], 3, lstm_hidden_size=8, lstm_layers=layers, lstm_head_size=8)
    scanned = fused.clone(fused_lstm=False)
    obs = jax.random.normal(jax.random.PRNGKey(0), (12, 3, 5))
    starts = jax.random.uniform(jax.random.PRNGKey(1), (12, 3)) < 0.2
    assert starts.any() and not starts.all()
    carry = jax.tree.map(lambda z: jax.random.normal(jax.random.PRNGKey(2), z.shape), fused.initial_carry((3,)))
    params = fused.init(jax.random.PRNGKey(3), carry, obs, starts)
    reference_params = scanned.init(jax.random.PRNGKey(3), carry, obs, starts)
    for a, b in zip(jax.tree.leaves(params), jax.tree.leaves(reference_params)):  # same names, same init
        np.testing.assert_array_equal(a, b)

    def loss(params, carry, module):
        new_carry, mean = module.apply(params, carry, obs, starts)
        return (mean**2).sum() + sum((part**3).sum() for part in jax.tree.leaves(new_carry))

    value, grads = jax.value_and_grad(loss, argnums=(0, 1))(params, carry, fused)
    lowered = jax.jit(jax.grad(loss), static_argnums=2).lower(params, carry, fused).as_text()
    assert ("pi_jax_lstm_forward" in lowered) == lstm_path.use_kernel(8)
    expected_value, expected_grads = jax.value_and_grad(loss, argnums=(0, 1))(params, carry, scanned)
    np.testing.assert_allclose(value, expected_value, rtol=1e-5)  # the CPU kernel rounds its own way
    assert float(jnp.abs(jax.tree.leaves(expected_grads[0])[0]).max()) > 1e-3
    for a, b in zip(jax.tree.leaves(grads), jax.tree.leaves(expected_grads)):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-6)


ARCHITECTURE_CHANGES = {
    "lstm_hidden_size": 8,
    "lstm_layers": 2,
    "lstm_head_size": 8,
    "nonlinear_hidden_sizes": (8,),
    "mlp_hidden_sizes": (8,),
}


@pytest.mark.parametrize("policy_name", POLICIES)
def test_a_branch_key_changes_the_network_of_exactly_the_policies_it_shapes(policy_name):
    """`key_shapes` (what reports count as a variant) against the networks themselves."""
    assert set(ARCHITECTURE_CHANGES) == set(BRANCH_KEYS) - {"lstm_learning_rate_scale"}

    def shapes(**overrides):
        module = make_policy(Config(policy=policy_name, **overrides), ACT)
        obs, starts = jnp.zeros((T, B, OBS)), jnp.zeros((T, B), bool)
        return jax.tree.map(
            jnp.shape, jax.eval_shape(module.init, jax.random.PRNGKey(0), module.initial_carry((B,)), obs, starts)
        )

    base = shapes()
    for key, value in ARCHITECTURE_CHANGES.items():
        assert (shapes(**{key: value}) != base) == key_shapes(key, policy_name), key
