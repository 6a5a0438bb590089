"""Policy and value networks (flax.linen).

Every policy is a sum of named branches and maps a time-major sequence to the
mean of a diagonal Gaussian over actions:

    policy.apply(params, carry, obs, starts) -> (carry, mean)
        obs    [T, B, obs_size]   (normalised observations)
        starts [T, B] bool        (True where obs is the first of an episode)
        mean   [T, B, action_size]
        carry  per-layer LSTM state ((c, h), ...) each [B, hidden], or () when
               the policy has no recurrent branch.

`policy.apply(..., method="branches")` returns the branch outputs separately, a
dict name -> [T, B, action_size], whose sum is the mean. The recurrent branch
resets its carry to zeros wherever `starts` is True, so the LSTM never sees
across an episode boundary, both while acting (T = 1) and when the loss re-runs
a whole rollout.

The log-std of the Gaussian is not part of these modules: the trainer keeps it
as its own parameter (state-independent, as in OpenAI Baselines PPO).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from pi_jax.config import POLICY_BRANCHES, Config
from pi_jax.models import taps
from pi_jax.models.lstm import fused_lstm, scanned_cell_lstm, tapped_lstm

Carry = Any

_HIDDEN_INIT = nn.initializers.orthogonal(np.sqrt(2.0))
_OUTPUT_INIT = nn.initializers.orthogonal(0.01)


class MLP(nn.Module):
    """tanh MLP: hidden layers, then a linear output layer of `out_size`."""

    hidden_sizes: Sequence[int]
    out_size: int
    output_scale: float = 0.01
    output_bias: bool = True

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for size in self.hidden_sizes:
            x = nn.tanh(nn.Dense(size, kernel_init=_HIDDEN_INIT)(x))
        return nn.Dense(
            self.out_size,
            use_bias=self.output_bias,
            kernel_init=nn.initializers.orthogonal(self.output_scale),
        )(x)


class LSTMStack(nn.Module):
    """`num_layers` `nn.OptimizedLSTMCell`s over a sequence, the carry zeroed at episode starts.

    `fused` (the default) runs each layer with `pi_jax.models.lstm.fused_lstm`, the
    cell's arithmetic with a hand-written backward pass; `fused=False` scans the
    cell itself and lets JAX differentiate it. Both use the same parameters.
    """

    hidden_size: int
    num_layers: int
    fused: bool = True

    @nn.compact
    def __call__(self, carry: Carry, xs: jax.Array, starts: jax.Array):
        """carry ((c, h), ...) [B, hidden] per layer, xs [T, B, in], starts [T, B] -> (carry, [T, B, hidden])."""
        run_layer = fused_lstm if self.fused else scanned_cell_lstm
        new_carry = []
        for layer in range(self.num_layers):
            cell = nn.OptimizedLSTMCell(self.hidden_size, name=f"layer_{layer}")
            if self.is_initializing():
                cell(carry[layer], xs[0])  # creates the cell's parameters
            if taps.recording_active():  # ACKTR's curvature pass: the layer reports its products
                cell_path = (*self.path, f"layer_{layer}")
                layer_carry, xs = tapped_lstm(cell.variables["params"], carry[layer], xs, starts, cell_path)
            else:
                layer_carry, xs = run_layer(cell.variables["params"], carry[layer], xs, starts)
            new_carry.append(layer_carry)
        return tuple(new_carry), xs


class RecurrentBranch(nn.Module):
    """The "integral" branch: LSTM layers over time, then two dense layers."""

    hidden_size: int
    num_layers: int
    head_size: int
    action_size: int
    fused_lstm: bool = True

    @nn.compact
    def __call__(self, carry: Carry, obs: jax.Array, starts: jax.Array):
        carry, features = LSTMStack(self.hidden_size, self.num_layers, self.fused_lstm, name="lstm")(carry, obs, starts)
        return carry, MLP((self.head_size,), self.action_size, name="head")(features)


class BranchPolicy(nn.Module):
    """Sum of the named branches; see the module docstring for shapes."""

    branch_names: tuple[str, ...]
    action_size: int
    lstm_hidden_size: int = 64
    lstm_layers: int = 1
    lstm_head_size: int = 64
    nonlinear_hidden_sizes: tuple[int, ...] = (16, 16)
    mlp_hidden_sizes: tuple[int, ...] = (64, 64)
    fused_lstm: bool = True
    """Run the LSTM with its hand-written backward pass (`pi_jax.models.lstm`); False: autodiff."""

    @property
    def is_recurrent(self) -> bool:
        return "lstm" in self.branch_names

    def initial_carry(self, batch_shape: tuple[int, ...] = ()) -> Carry:
        """Zero carry for a batch of `batch_shape` sequences (usable without params)."""
        if not self.is_recurrent:
            return ()
        zeros = jnp.zeros((*batch_shape, self.lstm_hidden_size), jnp.float32)
        return tuple((zeros, zeros) for _ in range(self.lstm_layers))

    def setup(self):
        builders = {
            "linear": lambda: nn.Dense(self.action_size, kernel_init=_OUTPUT_INIT),
            "nonlinear": lambda: MLP(self.nonlinear_hidden_sizes, self.action_size),
            "mlp": lambda: MLP(self.mlp_hidden_sizes, self.action_size),
            "scn_nonlinear": lambda: MLP(self.mlp_hidden_sizes, self.action_size, output_bias=False),
            "lstm": lambda: RecurrentBranch(
                self.lstm_hidden_size,
                self.lstm_layers,
                self.lstm_head_size,
                self.action_size,
                self.fused_lstm,
            ),
        }
        self.branch_modules = {name: builders[name]() for name in self.branch_names}

    def branches(self, carry: Carry, obs: jax.Array, starts: jax.Array):
        """Returns (carry, {branch name: [T, B, action_size]})."""
        outputs = {}
        for name, module in self.branch_modules.items():
            if name == "lstm":
                carry, outputs[name] = module(carry, obs, starts)
            else:
                outputs[name] = module(obs)
        return carry, outputs

    def __call__(self, carry: Carry, obs: jax.Array, starts: jax.Array):
        carry, outputs = self.branches(carry, obs, starts)
        return carry, sum(outputs.values())


class ValueNetwork(nn.Module):
    """The value network of every policy: a three-layer tanh MLP with one output."""

    hidden_sizes: tuple[int, ...] = (64, 64)

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        """obs [..., obs_size] -> value [...]."""
        return MLP(self.hidden_sizes, 1, output_scale=1.0)(obs)[..., 0]


def make_policy(config: Config, action_size: int) -> BranchPolicy:
    return BranchPolicy(
        branch_names=POLICY_BRANCHES[config.policy],
        action_size=action_size,
        lstm_hidden_size=config.lstm_hidden_size,
        lstm_layers=config.lstm_layers,
        lstm_head_size=config.lstm_head_size,
        nonlinear_hidden_sizes=tuple(config.nonlinear_hidden_sizes),
        mlp_hidden_sizes=tuple(config.mlp_hidden_sizes),
    )


def make_value(config: Config) -> ValueNetwork:
    return ValueNetwork(tuple(config.value_hidden_sizes))


def init_policy(module: BranchPolicy, key: jax.Array, obs_size: int) -> dict:
    """Fresh parameters of a policy network, from a one-step, one-environment dummy input."""
    obs = jnp.zeros((1, 1, obs_size))
    return module.init(key, module.initial_carry((1,)), obs, jnp.ones((1, 1), bool))


def init_value(module: ValueNetwork, key: jax.Array, obs_size: int) -> dict:
    """Fresh parameters of the value network, from a dummy observation."""
    return module.init(key, jnp.zeros((obs_size,)))


def param_count(params: Any) -> int:
    return int(sum(np.prod(x.shape) for x in jax.tree.leaves(params)))
