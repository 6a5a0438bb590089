"""The compiled program: recurrent consistency, seeds under vmap, determinism, learning."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import assert_same_bits

from pi_jax.learners.onpolicy.gaussian import gaussian
from pi_jax.learners.onpolicy.rollout import collect_rollout
from pi_jax.learners.ppo.trainer import PPOTrainer
from pi_jax.run.experiment import build_program, seed_keys, train
from pi_jax.tasks.envs import Env

pytestmark = pytest.mark.slow  # compiles training programs


def test_loss_replays_the_rollout_exactly(tiny_config):
    """Re-running the stored sequence from the stored carry gives the acting log-probs.

    This checks that the carry at the start of a rollout is what is stored, that
    it is reset at every episode start in both places, and that nothing else
    leaks between steps. Short episodes give terminations and truncations.
    """
    config = tiny_config.replace(seeds=1, episode_length=6, rollout_length=24)
    trainer = PPOTrainer(config, Env.from_config(config))

    def two_rollouts(key):
        state = trainer.init(key)
        params = jax.tree.map(lambda p: p + 0.2 * jnp.sin(jnp.arange(p.size).reshape(p.shape)), state.params)
        normalize = lambda obs: trainer.normalize(state.obs_stats, obs)  # noqa: E731
        actor, _ = collect_rollout(trainer.env, trainer.policy.apply, normalize, params, state.actor, key, 24)
        carry_at_start = actor.carry
        _, traj = collect_rollout(trainer.env, trainer.policy.apply, normalize, params, actor, key, 24)
        _, mean = trainer.policy.apply(params["policy"], carry_at_start, normalize(traj.obs), traj.starts)
        replayed = gaussian(mean, params["log_std"]).log_prob(traj.actions).sum(-1)
        return traj, replayed, carry_at_start

    traj, replayed, carry = jax.jit(two_rollouts)(jax.random.PRNGKey(3))
    assert bool(traj.truncations.any()) and bool(traj.terminations.any())
    assert float(jnp.abs(carry[0][1]).max()) > 1e-3  # a real, non-zero carry was carried over
    np.testing.assert_allclose(replayed, traj.log_probs, rtol=1e-5, atol=1e-5)


@pytest.fixture(scope="module")
def single_seed_program(tiny_config):
    return build_program(tiny_config.replace(seeds=1))


def train_alone(program, config, seed):
    state = program.init(seed_keys([seed]))
    done = 0
    while done < config.num_updates:
        n = min(config.updates_per_chunk, config.num_updates - done)
        state, _ = program.chunk(state, jnp.int32(n))
        done += n
    return state


def test_vmapped_seed_equals_the_seed_trained_alone(tiny_config, tiny_run, single_seed_program):
    _, vmapped, _ = tiny_run
    alone = train_alone(single_seed_program, tiny_config, seed=2)
    assert int(alone.update_count[0]) == tiny_config.num_updates
    for a, b in zip(jax.tree.leaves(alone.params), jax.tree.leaves(vmapped.params)):
        np.testing.assert_allclose(a[0], b[1], rtol=1e-4, atol=1e-5)
    # ...and the two seeds of the vmapped run did learn different things.
    leaf = jax.tree.leaves(vmapped.params["policy"])[0]
    assert float(jnp.abs(leaf[0] - leaf[1]).max()) > 1e-4


def test_the_same_seed_twice_is_identical(tiny_config, single_seed_program):
    first = train_alone(single_seed_program, tiny_config, seed=1)
    second = train_alone(single_seed_program, tiny_config, seed=1)
    assert_same_bits(first, second)


def test_a_partial_chunk_runs_only_its_updates(tiny_config, single_seed_program):
    """chunk(n=1) twice equals chunk(n=2) once; a skipped slot computes nothing and reports 0."""
    assert tiny_config.updates_per_chunk == 2
    program = single_seed_program
    start = program.init(seed_keys(1))
    whole, _ = program.chunk(start, jnp.int32(2))
    half, metrics = program.chunk(program.init(seed_keys(1)), jnp.int32(1))
    assert int(half.update_count[0]) == 1
    assert float(metrics["loss"][0, 0]) != 0.0 and float(metrics["loss"][0, 1]) == 0.0
    twice, _ = program.chunk(half, jnp.int32(1))
    assert int(twice.update_count[0]) == 2
    assert_same_bits(whole, twice)


def test_the_init_program_trains_exactly_as_an_optimised_vmapped_init(tiny_config, single_seed_program):
    """`Program.init` is compiled with less optimisation (it runs once); that changes no result.

    The parameters are equal bit for bit. Some physics quantities that MJX derives
    from the positions and velocities round differently; no step reads them back,
    so one chunk later the whole state is equal bit for bit.
    """
    two_seeds, keys = build_program(tiny_config), seed_keys(2)  # only its init compiles here
    assert tiny_config.seeds == 2
    assert_same_bits(two_seeds.init(keys).params, jax.jit(jax.vmap(two_seeds.trainer.init))(keys).params)

    program, keys = single_seed_program, seed_keys(1)
    state = program.init(keys)
    reference = jax.jit(jax.vmap(program.trainer.init))(keys)
    assert_same_bits(state.params, reference.params)
    for a, b in zip(jax.tree.leaves(state), jax.tree.leaves(reference)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-6)
    trained, _ = program.chunk(state, jnp.int32(1))
    trained_reference, _ = program.chunk(reference, jnp.int32(1))
    assert_same_bits(trained, trained_reference)


def test_pi_learns_inverted_pendulum(tmp_path):
    """A random policy keeps the pole up for about 5 steps; PPO with `pi` must do far better. Four
    seeds in one program, judged by their median and their worst learning curve, so that the
    CPU's float rounding (runs agree to about 7 digits across machines, then drift apart) cannot
    decide it (measured: final rewards 667 to 978 over seeds 1-4)."""
    from pi_jax import config as config_lib

    config = config_lib.from_dict(
        {
            "env": "brax-inverted_pendulum",
            "policy": "pi",
            "seeds": 4,
            "total_steps": 40_000,
            "num_envs": 16,
            "rollout_length": 64,
            "num_minibatches": 4,
            "num_epochs": 4,
            "learning_rate": 1e-3,
            "updates_per_chunk": 10,
        }
    )
    _, summary = train(config, tmp_path / "run", progress=False, tensorboard=False)
    seeds = summary["per_seed"].values()
    assert np.median([s["final_reward"] for s in seeds]) > 300, summary
    assert min(s["average_reward"] for s in seeds) > 30, summary


def test_seeds_acting_in_one_batch_equal_seeds_acting_in_turn(tiny_config, tiny_run):
    """rollout_batching="vmap" (one physics batch) computes what the default "map" does."""
    _, mapped, _ = tiny_run
    assert tiny_config.rollout_batching == "map"
    vmapped_all = build_program(tiny_config.replace(rollout_batching="vmap"))
    state = vmapped_all.init(seed_keys(2))
    for _ in range(tiny_config.num_updates // tiny_config.updates_per_chunk):
        state, _ = vmapped_all.chunk(state, jnp.int32(tiny_config.updates_per_chunk))
    for a, b in zip(jax.tree.leaves(state.params), jax.tree.leaves(mapped.params)):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-5)
