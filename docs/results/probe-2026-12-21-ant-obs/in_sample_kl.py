"""How much of an update's measured KL is the policy's move, and how much its fit of the very
actions it learned from, in real PPO updates restored from a run's checkpoint:

    python docs/results/probe-2026-12-21-ant-obs/in_sample_kl.py RUN_DIR STEP [UPDATES]

Restores the run's whole train state at checkpoint STEP and, for each seed, runs UPDATES (default
3) updates exactly as training does (the trainer's own `collect` and `learn`). Per update, on its
rollout:

    final_kl       the learner's (r - 1) - log r estimator at the rollout's sampled actions, the
                   actions the update learned from (as PPO's `approx_kl` is)
    exact_kl       the learner's closed-form KL of the two Gaussians (it reads no sampled action)
    fresh          the same estimator at fresh actions of the old policy, drawn at the same
                   observations: an unbiased estimate of exact_kl, to check it
    r - 1          the mean of r - 1 at the sampled actions: 0 in expectation at fresh ones; above
                   0 where the update made the very actions it saw more probable
    one std        A / 2 * (RMS change of the mean / exp(mean log_std))^2, the formula of
                   mean_shift_kl.py
    per-dim        the mean shift's part of exact_kl with the std of each dimension: sum over
                   dimensions of E[d_i^2] / (2 s_i^2), s_i the new std (as in exact_kl)

The carry and episode starts are the rollout's, so a recurrent policy's means are those it acted
with.
"""

import sys

import jax
import jax.numpy as jnp

from pi_jax.console import quiet  # noqa: F401  (before brax: drops known, harmless messages)

# isort: split
from pi_jax.learners.onpolicy.diagnostics import branch_outputs
from pi_jax.learners.onpolicy.gaussian import gaussian
from pi_jax.run import checkpoints
from pi_jax.run.directory import load_run_config
from pi_jax.run.experiment import build_program


def restored_state(run_dir: str, step: int):
    """(trainer, [S]-seed TrainState at checkpoint `step`)."""
    config = load_run_config(run_dir)
    program = build_program(config)
    manager = checkpoints.open_existing(run_dir)
    try:
        state = checkpoints.restore_train_state(manager, step, program.abstract_state(config.seeds))
    finally:
        manager.close()
    return program.trainer, state


def estimator(log_ratio: jax.Array) -> jax.Array:
    return jnp.mean(jnp.expm1(log_ratio) - log_ratio)


def kl_parts(before: dict, after: dict, data, policy_apply) -> dict[str, jax.Array]:
    """`fresh`, `r - 1`, `one std` and `per-dim` of the module docstring, for one update."""
    old = gaussian(sum(branch_outputs(before, data, policy_apply).values()), before["log_std"])
    new = gaussian(sum(branch_outputs(after, data, policy_apply).values()), after["log_std"])
    fresh = old.sample(jax.random.PRNGKey(0))
    sampled_log_ratio = new.log_prob(data.actions).sum(-1) - data.log_probs
    d2 = jnp.mean(jnp.square(new.mean - old.mean), axis=(0, 1))
    return {
        "fresh": estimator(new.log_prob(fresh).sum(-1) - old.log_prob(fresh).sum(-1)),
        "r - 1": jnp.mean(jnp.expm1(sampled_log_ratio)),
        "one std": d2.size / 2 * d2.mean() * jnp.exp(-2 * after["log_std"].mean()),
        "per-dim": jnp.sum(d2 * jnp.exp(-2 * after["log_std"])) / 2,
    }


def report(run_dir: str, step: int, updates: int) -> None:
    trainer, states = restored_state(run_dir, step)

    @jax.jit
    def one_update(state):
        state, data, epoch_key, _ = trainer.collect(state)
        new_state, metrics = trainer.learn(state, data, epoch_key)
        parts = kl_parts(state.params, new_state.params, data, trainer.policy.apply)
        return new_state, {"final_kl": metrics["final_kl"], "exact_kl": metrics["exact_kl"], **parts}

    for index, seed in enumerate(load_run_config(run_dir).seed_numbers):
        state = jax.tree.map(lambda x, i=index: x[i], states)
        for update in range(step + 1, step + updates + 1):
            state, values = one_update(state)
            values = {name: float(value) for name, value in values.items()}
            shown = ", ".join(f"{name} {value:.4f}" for name, value in values.items())
            print(
                f"{run_dir} seed {seed}, update {update}: {shown}; final_kl / exact_kl "
                f"{values['final_kl'] / values['exact_kl']:.2f}",
                flush=True,
            )


if __name__ == "__main__":
    run, step, *rest = sys.argv[1:]
    report(run, int(step), int(rest[0]) if rest else 3)
