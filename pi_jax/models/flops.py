"""How much arithmetic the networks of a config do: multiply-adds per sample, and the floating-point
operations of one PPO learning phase, from which `python -m pi_jax.bench` reports the learner's
achieved GFLOP/s.

A dense layer of `n_in` inputs and `n_out` outputs is n_in x n_out multiply-adds per sample; an
LSTM layer is its input projection (n_in x 4H) and its recurrent product (H x 4H) per step. The
backward pass of a layer costs twice its forward (the gradients of its input and of its weights),
so a forward-and-backward pass is 3 x the forward multiply-adds, and a multiply-add is 2 FLOPs.
Elementwise work (activations, gates, the loss, Adam) is left out: it is a few percent of these.

The paper preset's `pi` on Hopper-v5 (11 observations, 3 actions): 28,865 multiply-adds per
sample (the LSTM's recurrent product 16,384 of them), 17.7 GFLOP per update of 5 seeds.
"""

from __future__ import annotations

from collections.abc import Sequence

from pi_jax.config import POLICY_BRANCHES, Config


def dense_stack(n_in: int, hidden: Sequence[int], n_out: int) -> int:
    """Multiply-adds per sample of an MLP: `hidden` layers, then an output layer of `n_out`."""
    sizes = [n_in, *hidden, n_out]
    return sum(a * b for a, b in zip(sizes, sizes[1:]))


def lstm_branch(config: Config, obs_size: int, action_size: int) -> int:
    """The recurrent branch: every LSTM layer's input projection and recurrent product, then its head."""
    hidden = config.lstm_hidden_size
    inputs = [obs_size, *[hidden] * (config.lstm_layers - 1)]
    layers = sum(n_in * 4 * hidden + hidden * 4 * hidden for n_in in inputs)
    return layers + dense_stack(hidden, [config.lstm_head_size], action_size)


def policy_macs(config: Config, obs_size: int, action_size: int) -> int:
    """Multiply-adds per sample of the policy's forward pass: the sum of its branches'."""
    branches = {
        "linear": lambda: obs_size * action_size,
        "nonlinear": lambda: dense_stack(obs_size, config.nonlinear_hidden_sizes, action_size),
        "mlp": lambda: dense_stack(obs_size, config.mlp_hidden_sizes, action_size),
        "scn_nonlinear": lambda: dense_stack(obs_size, config.mlp_hidden_sizes, action_size),
        "lstm": lambda: lstm_branch(config, obs_size, action_size),
    }
    return sum(branches[name]() for name in POLICY_BRANCHES[config.policy])


def value_macs(config: Config, obs_size: int) -> int:
    """Multiply-adds per sample of the value network's forward pass."""
    return dense_stack(obs_size, config.value_hidden_sizes, 1)


def learning_flops(config: Config, obs_size: int, action_size: int) -> float:
    """FLOPs of one PPO update's learning phase for all of the config's seeds: every epoch's pass
    over the rollout's samples, forward and backward through the policy and the value network."""
    macs = policy_macs(config, obs_size, action_size) + value_macs(config, obs_size)
    samples = config.num_envs * config.rollout_length * config.num_epochs * config.seeds
    return 2.0 * 3.0 * macs * samples
