"""Where one PPO learning phase's time goes: its pieces timed alone, each as the learner runs it.

    python docs/results/learner-profile-2026-12-25/profile.py Hopper-v5 [--policy pi] [--config paper]

The learning phase is num_epochs x num_minibatches optimiser steps in sequence (320 in the paper
preset), each on one minibatch of whole sequences, for every seed (vmapped, the seeds split over
the CPU devices as the trainer splits them). Each piece below runs the same number of times in
the same kind of loop (a `lax.scan` of 320 steps, vmapped over the seeds, split over the
devices), on the rollout's real data, each step fed a scalar from the step before so that XLA
can neither hoist nor drop it. A piece's time includes its loop's bookkeeping; the full phase
minus the loss's gradient, the optimiser and the gathers is what runs between them.

An XLA trace (`jax.profiler`) names the kernels but charges each of the ~700 small kernels per
step about 1 us of tracing: it put a quarter of the phase in the optimiser, where taking the
optimiser out saves far less. So the pieces are timed, not traced. Each figure is the fastest of
ROUNDS calls, the pieces alternating.
"""

from __future__ import annotations

import argparse
import json
import time

import pi_jax

ROUNDS = 7


def main() -> None:
    pi_jax.setup()
    import jax
    import jax.numpy as jnp

    from pi_jax import config as config_lib
    from pi_jax.config import as_run
    from pi_jax.learners.ppo.losses import ppo_loss
    from pi_jax.learners.ppo.trainer import minibatch_order, sequences
    from pi_jax.models import lstm_kernel, lstm_loops
    from pi_jax.models.lstm import cell_weights
    from pi_jax.run.devices import split_seeds
    from pi_jax.run.experiment import build_program, seed_keys

    parser = argparse.ArgumentParser()
    parser.add_argument("env")
    parser.add_argument("--policy", default="pi")
    parser.add_argument("--config", default="paper")
    parser.add_argument("--out")
    args = parser.parse_args()
    config = as_run(config_lib.from_dict({"env": args.env, "policy": args.policy}, base=config_lib.load(args.config)))
    program = build_program(config)
    trainer, seeds = program.trainer, config.seeds
    state = program.place(program.init(seed_keys(seeds)))
    collect = split_seeds(trainer.collect_seeds, seeds, program.devices, donate=False)
    state, data, epoch_keys, _ = jax.block_until_ready(collect(state))
    steps = config.num_epochs * config.num_minibatches

    def minibatches(key):
        """[steps, envs_per_minibatch] every step's environments, epoch after epoch."""
        keys = jax.random.split(key, config.num_epochs)
        return jax.vmap(lambda k: minibatch_order(k, config))(keys).reshape(steps, -1)

    def nudge(tree, x):
        """`tree` with the scalar `x` (the step before's output, ~0) added to its float leaves."""
        return jax.tree.map(lambda a: a + x.astype(a.dtype) if jnp.issubdtype(a.dtype, jnp.floating) else a, tree)

    def first_leaf_sum(tree):
        return jax.tree.leaves(tree)[0].sum() * 0.0

    def loop(step):
        """One seed's 320 steps of `step(x, batch) -> scalar`, over the learner's minibatches."""

        def per_seed(state, data, key):
            order = minibatches(key)
            x, _ = jax.lax.scan(lambda x, envs: (step(x, state, sequences(data, envs)), None), jnp.float32(0), order)
            return x

        return per_seed

    params_of = lambda state: state.params  # noqa: E731
    loss_grad = jax.value_and_grad(ppo_loss, has_aux=True)

    def gathers(x, state, batch):
        return sum(leaf.sum() for leaf in jax.tree.leaves(batch) if jnp.issubdtype(leaf.dtype, jnp.floating)) * 0.0 + x

    def loss_and_gradient(x, state, batch):
        (loss, _), grads = loss_grad(
            nudge(params_of(state), x), batch, trainer.policy.apply, trainer.value.apply, config
        )
        return x + sum(g.sum() for g in jax.tree.leaves(grads)) * 0.0 + loss * 0.0

    def policy_gradient(x, state, batch):
        params = nudge(params_of(state)["policy"], x)
        grads = jax.grad(lambda p: trainer.policy.apply(p, batch.carry, batch.obs, batch.starts)[1].sum())(params)
        return x + sum(g.sum() for g in jax.tree.leaves(grads)) * 0.0

    def value_gradient(x, state, batch):
        params = nudge(params_of(state)["value"], x)
        grads = jax.grad(lambda p: trainer.value.apply(p, batch.obs).sum())(params)
        return x + sum(g.sum() for g in jax.tree.leaves(grads)) * 0.0

    def lstm_weights(state):
        return cell_weights(params_of(state)["policy"]["params"]["branch_modules_lstm"]["lstm"]["layer_0"])

    def recurrence(backward: bool, loops=lstm_loops):
        def step(x, state, batch):
            weights = lstm_weights(state)
            z = nudge(batch.obs @ weights.input_kernel + weights.bias, x)
            carry = (batch.carry[0][0], batch.carry[0][1])
            last, hs, residuals = loops.recurrent_forward(z, weights.hidden_kernel, carry, batch.starts)
            if not backward:
                return x + hs[-1].sum() * 0.0
            out = loops.recurrent_backward(weights.hidden_kernel, batch.starts, hs, last, residuals)
            return x + out[1][0].sum() * 0.0 + out[2].sum() * 0.0

        return step

    def optimiser(x, state, batch):
        grads = nudge(params_of(state), x + batch.advantages[0, 0] * 0.0)
        updates, _ = trainer.optimizer.update(grads, state.opt_state, params_of(state))
        return x + sum(u.sum() for u in jax.tree.leaves(updates)) * 0.0

    pieces = {
        "learning phase (as trained)": None,
        "loss, value and gradient (forward and backward, every network)": loss_and_gradient,
        "policy forward and backward (all branches)": policy_gradient,
        "value network forward and backward": value_gradient,
        "optimiser (clip, Adam, step scales)": optimiser,
        "minibatch gathers": gathers,
    }
    if trainer.policy.is_recurrent:
        pieces["LSTM recurrence forward (XLA loops)"] = recurrence(False)
        pieces["LSTM recurrence forward and backward (XLA loops)"] = recurrence(True)
        if lstm_kernel.available():
            pieces["LSTM recurrence forward (C++ kernel)"] = recurrence(False, lstm_kernel)
            pieces["LSTM recurrence forward and backward (C++ kernel)"] = recurrence(True, lstm_kernel)
    compiled = {}
    for name, step in pieces.items():
        if step is None:
            fn = lambda inputs: trainer.learn_seeds(*inputs)[1]["loss"]  # noqa: E731
        else:
            fn = lambda inputs, step=step: jax.vmap(loop(step))(*inputs)  # noqa: E731
        run = split_seeds(fn, seeds, program.devices, donate=False)
        compiled[name] = run
        jax.block_until_ready(run((state, data, epoch_keys)))
        jax.block_until_ready(run((state, data, epoch_keys)))
    best = {name: float("inf") for name in pieces}
    for _ in range(ROUNDS):
        for name, run in compiled.items():
            start = time.perf_counter()
            jax.block_until_ready(run((state, data, epoch_keys)))
            best[name] = min(best[name], time.perf_counter() - start)
    full = best["learning phase (as trained)"]
    between = full - sum(
        best[n]
        for n in (
            "loss, value and gradient (forward and backward, every network)",
            "optimiser (clip, Adam, step scales)",
            "minibatch gathers",
        )
    )
    best["what runs between them (full minus loss, optimiser, gathers)"] = between
    print(
        f"\n{config.env} / {config.policy} / {args.config}, {seeds} seeds on {len(program.devices)} devices, "
        f"{steps} steps per update; LSTM loops: {program.lstm_loops()}"
    )
    print("| piece | seconds per update | share of the phase | per step |")
    print("| --- | --- | --- | --- |")
    for name, seconds in best.items():
        print(f"| {name} | {seconds:.3f} | {seconds / full:.0%} | {1e6 * seconds / steps:.0f} us |")
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"env": config.env, "policy": config.policy, "config": args.config, "seconds": best}, f, indent=1)


if __name__ == "__main__":
    main()
