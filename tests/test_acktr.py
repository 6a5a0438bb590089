"""ACKTR: the block each parameter of each policy gets, statistics that reproduce the gradient,
learning, and the same program properties as PPO (seeds, resume)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pi_jax import config as config_lib
from pi_jax.config import POLICIES
from pi_jax.learners.acktr import curvature, kfac
from pi_jax.learners.onpolicy.rollout import SequenceBatch
from pi_jax.models.lstm import GATES
from pi_jax.tasks.envs import Env


@pytest.fixture(scope="module")
def env():
    return Env("brax-inverted_pendulum")


def acktr_config(policy, **changes):
    return config_lib.load("tiny").replace(algorithm="acktr", policy=policy, **changes)


def trainer_of(config, env):
    from pi_jax.learners.acktr.trainer import ACKTRTrainer

    return ACKTRTrainer(config, env)


@pytest.mark.parametrize("policy", POLICIES)
def test_every_parameter_gets_the_block_intended(policy, env):
    trainer = trainer_of(acktr_config(policy, lstm_layers=2 if policy == "lstm" else 1), env)
    kinds = trainer.plan.of()
    leaves = {tuple(k.key for k in path) for path, _ in jax.tree_util.tree_leaves_with_path(trainer.abstract_params())}
    assert set(kinds) == leaves  # every leaf has a block...
    assert trainer.plan.plain == ()  # ...and none is left to the plain gradient
    assert kinds[("log_std",)] == "diagonal" and trainer.plan.exact_diagonals[("log_std",)] == 2.0
    assert all(kind == "kronecker" for leaf, kind in kinds.items() if leaf != ("log_std",))
    by_layer = {block.layer: block for block in trainer.plan.kronecker}
    cells = sorted({layer[:-1] for layer in by_layer if layer[-1] == "lstm_input"})
    assert len(cells) == {"pi": 1, "lstm": 2}.get(policy, 0)
    for cell in cells:  # W_x with the bias; W_h on its own, sharing W_x's output gradient
        inputs, recurrent = by_layer[(*cell, "lstm_input")], by_layer[(*cell, "lstm_recurrent")]
        assert inputs.kernels == tuple((*cell, f"i{g}", "kernel") for g in GATES)
        assert inputs.biases == tuple((*cell, f"h{g}", "bias") for g in GATES)
        assert recurrent.kernels == tuple((*cell, f"h{g}", "kernel") for g in GATES) and not recurrent.biases
        assert recurrent.output_grads_of == inputs.layer
    dense = [b for b in trainer.plan.kronecker if b.layer[-1] not in ("lstm_input", "lstm_recurrent")]
    assert all(b.kernels == ((*b.layer, "kernel"),) for b in dense)


def random_batch(trainer, config, key):
    t, n, obs = config.rollout_length, config.num_envs, trainer.env.observation_size
    k1, k2, k3 = jax.random.split(key, 3)
    zeros = jnp.zeros((t, n))
    return SequenceBatch(
        carry=trainer.policy.initial_carry((n,)),
        obs=jax.random.normal(k1, (t, n, obs)),
        starts=jax.random.bernoulli(k2, 0.2, (t, n)),
        actions=jax.random.normal(k3, (t, n, trainer.env.action_size)),
        log_probs=zeros,
        values=zeros,
        advantages=zeros,
        returns=zeros,
    )


@pytest.mark.parametrize("policy", ["pi", "scn"])
def test_the_recorded_statistics_reproduce_every_blocks_gradient(policy, env):
    """For a dense product s = a W, dL/dW = sum over samples of a^T dL/ds: the recorded inputs and
    output gradients must give back the Fisher loss's own weight gradient, block by block, the
    LSTM's recurrent kernel (inputs h_{t-1}, over steps and episode resets) included."""
    config = acktr_config(policy)
    trainer = trainer_of(config, env)
    params = trainer.init_params(jax.random.PRNGKey(1))
    batch = random_batch(trainer, config, jax.random.PRNGKey(2))
    loss = curvature.fisher_loss(trainer.policy, trainer.value, params, batch, jax.random.PRNGKey(3))
    zeros = curvature.zero_perturbations(trainer.plan, trainer.policy, trainer.value, params, batch)
    output_grads, inputs = jax.grad(loss, has_aux=True)(zeros)
    weight_grads = jax.grad(
        lambda p: curvature.fisher_loss(trainer.policy, trainer.value, p, batch, jax.random.PRNGKey(3))(zeros)[0]
    )(params)
    for block in trainer.plan.kronecker:
        a = inputs[block.layer].reshape(-1, inputs[block.layer].shape[-1])
        if block.biases:
            a = jnp.concatenate([a, jnp.ones((a.shape[0], 1))], axis=1)
        g = output_grads[block.grads_layer].reshape(a.shape[0], -1)
        np.testing.assert_allclose(
            a.T @ g, kfac._block_matrix(weight_grads, block), rtol=2e-3, atol=2e-6, err_msg=str(block.layer)
        )


@pytest.fixture(scope="module")
def acktr_tiny_run(tmp_path_factory):
    """The tiny config trained with ACKTR: 5 seeds (3 per device on 2 cores, where a vmapped
    ACKTR update used to hang; docs/acktr.md), in one go."""
    from pi_jax.run.experiment import train

    config = acktr_config("pi", seeds=5)
    run_dir = tmp_path_factory.mktemp("acktr") / "run"
    state, summary = train(config, run_dir, progress=False)
    return config, run_dir, state, summary


@pytest.mark.slow
def test_a_seed_trained_with_others_equals_the_seed_trained_alone(acktr_tiny_run):
    from pi_jax.run.experiment import build_program, seed_keys

    config, _, together, summary = acktr_tiny_run
    assert summary["status"] == "completed"
    program = build_program(config.replace(seeds=1))
    state = program.init(seed_keys(2)[1:])
    for _ in range(config.num_updates // config.updates_per_chunk):
        state, _ = program.chunk(state, jnp.int32(config.updates_per_chunk))
    for a, b in zip(jax.tree.leaves(state.params), jax.tree.leaves(together.params)):
        np.testing.assert_allclose(a[0], b[1], rtol=1e-4, atol=1e-5)
    for a, b in zip(jax.tree.leaves(state.opt_state.factors), jax.tree.leaves(together.opt_state.factors)):
        np.testing.assert_allclose(a[0], b[1], rtol=1e-4, atol=1e-5)  # the K-FAC statistics too


@pytest.mark.slow
def test_interrupt_and_resume_equals_one_go_bitwise(acktr_tiny_run, tmp_path):
    from conftest import assert_same_bits

    from pi_jax.run.experiment import train

    config, one_go_dir, one_go, _ = acktr_tiny_run
    _, stopped = train(config, tmp_path / "run", progress=False, stop_after_updates=2)
    assert stopped["status"] == "interrupted"
    resumed, summary = train(config, tmp_path / "run", resume=True, progress=False)
    assert summary["status"] == "completed"
    assert_same_bits(resumed, one_go)  # parameters, K-FAC factors, eigenbases and momentum
    rows = lambda path: [line.rsplit(",", 1)[0] for line in path.read_text().splitlines()]  # noqa: E731
    assert rows(tmp_path / "run" / "metrics.csv") == rows(one_go_dir / "metrics.csv")


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["pi", "mlp"])
def test_acktr_learns_inverted_pendulum(policy, tmp_path):
    """An untrained policy keeps the pole up for about 5 steps; ACKTR must do far better. Four
    seeds in one program, judged by their median and their worst learning curve: one seed's
    final reward moves by hundreds with the CPU's float rounding (measured: 117 to 968 for `pi`
    and 142 to 1000 for `mlp` over seeds 1-4, medians 286 and 349; mean rewards over the whole
    run 93 to 235)."""
    from pi_jax.run.experiment import train

    config = config_lib.load("acktr").replace(
        env="brax-inverted_pendulum", policy=policy, seeds=4, total_steps=100_000, num_envs=16, updates_per_chunk=10
    )
    _, summary = train(config, tmp_path / "run", progress=False, tensorboard=False)
    seeds = summary["per_seed"].values()
    assert np.median([s["final_reward"] for s in seeds]) > 100, summary
    assert min(s["average_reward"] for s in seeds) > 30, summary


@pytest.mark.slow
def test_report_shows_acktr_beside_ppo(acktr_tiny_run, tiny_run, tmp_path):
    from pi_jax.analysis.report import write_report

    _, acktr_dir, _, acktr_summary = acktr_tiny_run
    assert acktr_summary["algorithm"] == "acktr" and tiny_run[2]["algorithm"] == "ppo"
    result = write_report([acktr_dir, tiny_run[0]], tmp_path)
    assert result["header"] == ["task", "average: pi", "average: pi/acktr", "final: pi", "final: pi/acktr"]
    mean = np.mean([s["average_reward"] for s in acktr_summary["per_seed"].values()])
    assert result["rows"][0][2].startswith(f"{mean:.1f} ± ")


@pytest.fixture(scope="module")
def adaptive_run(tmp_path_factory):
    """The tiny config with acktr_cont.py's KL-adaptive step size and separate value K-FAC, in one go."""
    from pi_jax.run.experiment import train

    config = acktr_config(
        "pi",
        seeds=2,
        kfac_desired_kl=0.002,
        anneal_learning_rate=False,
        learning_rate=0.03,
        value_fit="separate",
        value_fit_steps=3,
    )
    run_dir = tmp_path_factory.mktemp("adaptive") / "run"
    state, summary = train(config, run_dir, progress=False)
    return config, run_dir, state, summary


@pytest.mark.slow
def test_the_adaptive_step_size_is_set_by_each_updates_kl_and_resumes_bitwise(adaptive_run, tmp_path):
    """metrics.csv's learning_rate is each update's step size: 0.03 first, then the rule applied
    to the KL after the update before (approx_kl); it is state, as the value network's own K-FAC
    is, so a resumed run equals one go. (The rule within float32 rounding: XLA may divide by 1.5
    inside the program as a multiplication.)"""
    from conftest import assert_same_bits

    from pi_jax.run.directory import read_metrics
    from pi_jax.run.experiment import train

    config, run_dir, one_go, _ = adaptive_run
    rows = read_metrics(run_dir)
    for seed in (1, 2):
        mine = [row for row in rows if row["seed"] == seed]
        step = np.float32(0.03)
        for row in mine:
            np.testing.assert_allclose(row["learning_rate"], step, rtol=1e-6)
            step = np.float32(kfac.adapted_step_size(step, np.float32(row["approx_kl"]), 0.002))
        np.testing.assert_allclose(one_go.opt_state.policy.step_size[seed - 1], step, rtol=1e-6)
    _, stopped = train(config, tmp_path / "run", progress=False, stop_after_updates=2)
    assert stopped["status"] == "interrupted"
    resumed, _ = train(config, tmp_path / "run", resume=True, progress=False)
    assert_same_bits(resumed, one_go)


def test_the_separate_value_fit_is_the_value_networks_own_damped_natural_gradient(env):
    """`value_fit: separate`: the policy's and the value network's blocks split the plan; the value
    network's statistics are its Gauss-Newton factors (A of its inputs, G = 4 E[noise^2] at its
    output), and one fit step is -lr * scale * (A (x) G + damping I)^-1 g, block by block."""
    from test_kfac import dense_natural_gradient

    config = acktr_config("mlp", value_fit="separate", value_fit_steps=1)
    trainer = trainer_of(config, env)
    policy_leaves, value_leaves = set(trainer.policy_plan.of()), set(trainer.value_plan.of())
    assert policy_leaves | value_leaves == set(trainer.plan.of()) and not policy_leaves & value_leaves
    assert {leaf[0] for leaf in value_leaves} == {"value"} and len(trainer.value_plan.kronecker) == 3

    t, n = config.rollout_length, config.num_envs
    obs = jax.random.normal(jax.random.PRNGKey(1), (t, n, env.observation_size))
    batch = curvature.dummy_batch(config, env.observation_size, None)._replace(
        obs=obs, returns=jax.random.normal(jax.random.PRNGKey(2), (t, n))
    )
    value_params = curvature.part(trainer.init_params(jax.random.PRNGKey(0)), curvature.VALUE_PART)
    fit_key = jax.random.PRNGKey(3)
    (step_key,) = jax.random.split(fit_key, 1)
    factors = curvature.value_fisher_factors(trainer.value_plan, trainer.value, value_params, batch, step_key)
    shapes = {b.layer: kfac._block_matrix(value_params, b).shape for b in trainer.value_plan.kronecker}
    first = next(b.layer for b in trainer.value_plan.kronecker if shapes[b.layer][0] == env.observation_size + 1)
    last = next(b.layer for b in trainer.value_plan.kronecker if shapes[b.layer][1] == 1)
    rows = np.concatenate([np.asarray(obs).reshape(t * n, -1), np.ones((t * n, 1))], axis=1)
    np.testing.assert_allclose(factors[first].inputs, rows.T @ rows / (t * n), rtol=1e-5, atol=1e-6)
    noise = np.asarray(jax.random.normal(step_key, (t, n)))
    np.testing.assert_allclose(factors[last].output_grads, [[4 * np.mean(noise**2)]], rtol=1e-5)

    start_state = trainer.value_optimizer.init(value_params)
    fitted, state, first_grads = trainer.fit_value(value_params, start_state, batch, fit_key)
    grads = jax.grad(trainer.value_error, argnums=1)(batch, value_params)
    for ours, theirs in zip(jax.tree.leaves(first_grads), jax.tree.leaves(grads)):  # compiled in the scan
        np.testing.assert_allclose(ours, theirs, rtol=1e-5, atol=1e-5 * float(np.abs(theirs).max()))
    for block in trainer.value_plan.kronecker:
        expected = (
            -config.value_learning_rate
            * float(state.trust_scale)
            * dense_natural_gradient(factors[block.layer], kfac._block_matrix(grads, block), config.value_kfac_damping)
        )
        step = kfac._block_matrix(fitted, block) - kfac._block_matrix(value_params, block)
        np.testing.assert_allclose(step, expected, rtol=2e-3, atol=1e-3 * float(np.abs(expected).max()))


@pytest.mark.parametrize(
    "changes, message",
    [
        (dict(value_fit="both"), "value_fit must be one of joint, separate, got 'both'"),
        (dict(value_fit="separate", algorithm="ppo"), "value_fit: separate trains ACKTR's value network"),
        (dict(value_fit="separate", value_fit_steps=0), "value_fit_steps must be at least 1, got 0"),
        (dict(value_fit="separate", value_kfac_damping=0.0), "value_kfac_damping must be positive, got 0.0"),
    ],
)
def test_the_separate_value_fit_refuses_what_it_cannot_do(changes, message):
    with pytest.raises(config_lib.ConfigError, match=message):
        config_lib.from_dict({"algorithm": "acktr", **changes}, base=config_lib.load("tiny"))


@pytest.mark.parametrize(
    "changes, message",
    [
        (dict(algorithm="ppo"), "kfac_desired_kl adapts ACKTR's step size; it needs algorithm: acktr"),
        (dict(anneal_learning_rate=True), "set anneal_learning_rate: false"),
        (dict(kfac_desired_kl=-1.0), "kfac_desired_kl must be positive (or null), got -1.0"),
    ],
)
def test_the_adaptive_step_size_refuses_what_it_cannot_do(changes, message):
    base = dict(algorithm="acktr", kfac_desired_kl=0.002, anneal_learning_rate=False)
    with pytest.raises(config_lib.ConfigError, match=message.replace("(", "\\(").replace(")", "\\)")):
        config_lib.from_dict({**base, **changes}, base=config_lib.load("tiny"))
