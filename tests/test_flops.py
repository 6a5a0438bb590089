"""The bench's FLOP count (pi_jax.models.flops) against XLA's own count of the same networks."""

import jax
import jax.numpy as jnp
import pytest

from pi_jax import config as config_lib
from pi_jax.models.flops import learning_flops, policy_macs, value_macs
from pi_jax.models.networks import init_policy, init_value, make_policy, make_value

OBS, ACTIONS, BATCH = 11, 3, 64  # Hopper-v5's sizes


def xla_flops_per_sample(fn, *args) -> float:
    analysis = jax.jit(fn).lower(*args).compile().cost_analysis()
    analysis = analysis[0] if isinstance(analysis, list) else analysis
    return analysis["flops"] / BATCH


@pytest.mark.parametrize("policy", ["pi", "scn", "mlp", "lstm", "linear"])
def test_the_policys_multiply_adds_are_xlas_count_less_its_elementwise_work(policy, monkeypatch):
    """One step of 64 sequences (the LSTM's loop of one step, XLA's path: the C++ kernel's call
    has no cost XLA can see): XLA counts 2 FLOPs a multiply-add and a few percent more for the
    activations, gates and biases."""
    monkeypatch.setenv("PI_JAX_LSTM_KERNEL", "xla")
    from pi_jax.models import lstm_path

    lstm_path.forget()
    config = config_lib.load("paper").replace(policy=policy)
    module = make_policy(config, ACTIONS)
    params = init_policy(module, jax.random.PRNGKey(0), OBS)
    carry, starts = module.initial_carry((BATCH,)), jnp.zeros((1, BATCH), bool)
    xla = xla_flops_per_sample(lambda p, o: module.apply(p, carry, o, starts)[1], params, jnp.ones((1, BATCH, OBS)))
    ours = 2 * policy_macs(config, OBS, ACTIONS)
    assert ours <= xla <= 1.1 * ours
    lstm_path.forget()


def test_the_value_networks_multiply_adds_and_one_updates_flops():
    config = config_lib.load("paper")
    module = make_value(config)
    params = init_value(module, jax.random.PRNGKey(0), OBS)
    xla = xla_flops_per_sample(module.apply, params, jnp.ones((BATCH, OBS)))
    assert 2 * value_macs(config, OBS) <= xla <= 1.05 * 2 * value_macs(config, OBS)
    # the paper preset's update: 10 epochs over 32 envs x 64 steps of 5 seeds, 3 passes' worth each
    samples = 10 * 32 * 64 * 5
    macs = policy_macs(config, OBS, ACTIONS) + value_macs(config, OBS)
    assert learning_flops(config, OBS, ACTIONS) == 6 * macs * samples
