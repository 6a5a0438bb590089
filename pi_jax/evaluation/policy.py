"""Trained policies for plain Python and numpy: `load_policy(path)`.

    policy = pi_jax.load_policy("runs/hopper-pi-...", seed=1, branch="all")
    carry = policy.initial_carry()               # at every episode start
    action, carry = policy(obs, carry)           # obs [obs_size] -> action [action_size]
    actions, carry = policy.batch(obs, carry)    # obs [B, obs_size], carry from initial_carry(B)

Actions are the deterministic mean of the Gaussian, unclipped (the environments
clip to [-1, 1]); observations are normalised inside exactly as in training.
`branch` picks one branch of a `pi` policy alone ("linear", "nonlinear", "lstm")
for the paper's ablation; the branch actions of a `pi` policy sum to its "all" action.
"""

from __future__ import annotations

import functools
import pathlib
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from pi_jax.console import quiet  # noqa: F401  (before brax: drops known, harmless messages)

# isort: split
from brax.training.acme import running_statistics, specs

from pi_jax.config import Config, ConfigError
from pi_jax.learners.acting import normalize_observations, policy_mean, weighted_mean
from pi_jax.models.networks import POLICY_BRANCHES, init_policy, make_policy
from pi_jax.run import checkpoints
from pi_jax.run.directory import load_run_config
from pi_jax.run.merge import part_dirs

ALL = "all"


def branch_choices(policy_name: str) -> tuple[str, ...]:
    """The `branch` values a policy accepts: "all", plus each branch of `pi`."""
    return (ALL, *POLICY_BRANCHES["pi"]) if policy_name == "pi" else (ALL,)


def check_branch(policy_name: str, branch: str) -> None:
    if branch not in branch_choices(policy_name):
        raise ConfigError(
            f"branch {branch!r} is not available for policy {policy_name!r}; "
            f"choose from: {', '.join(branch_choices(policy_name))}"
        )


def branch_weights(policy_name: str, branch: str) -> np.ndarray:
    """[num_branches] 0/1 weights that select `branch` (all ones for "all")."""
    names = POLICY_BRANCHES[policy_name]
    return np.array([1.0 if branch in (ALL, name) else 0.0 for name in names], np.float32)


class Policy:
    """One seed's trained policy (see the module docstring)."""

    def __init__(self, config: Config, params: dict, obs_stats, branch: str = ALL, step: int | None = None):
        check_branch(config.policy, branch)
        self.config, self.branch, self.step = config, branch, step
        self.module = make_policy(config, int(params["log_std"].shape[-1]))
        self.params, self.obs_stats = params, obs_stats
        self._weights = jnp.asarray(branch_weights(config.policy, branch))
        self._act = jax.jit(functools.partial(_act, self.module, config.normalize_observations))

    @property
    def observation_size(self) -> int:
        return int(self.obs_stats.mean.shape[-1])

    @property
    def action_size(self) -> int:
        return int(self.params["log_std"].shape[-1])

    def initial_carry(self, batch_size: int | None = None) -> Any:
        """Zero carry for one observation, or for a batch of `batch_size`."""
        carry = self.module.initial_carry(() if batch_size is None else (batch_size,))
        return jax.tree.map(np.asarray, carry)

    def batch(self, obs: np.ndarray, carry: Any) -> tuple[np.ndarray, Any]:
        """obs [B, obs_size] -> (actions [B, action_size], carry)."""
        obs = np.asarray(obs, np.float32)
        if obs.ndim != 2 or obs.shape[1] != self.observation_size:
            raise ValueError(f"expected observations of shape [B, {self.observation_size}], got {obs.shape}")
        action, carry = self._act(self.params, self.obs_stats, self._weights, carry, obs)
        return np.asarray(action), jax.tree.map(np.asarray, carry)

    def __call__(self, obs: np.ndarray, carry: Any) -> tuple[np.ndarray, Any]:
        """obs [obs_size] -> (action [action_size], carry)."""
        obs = np.asarray(obs, np.float32)
        if obs.shape != (self.observation_size,):
            raise ValueError(f"expected an observation of shape [{self.observation_size}], got {obs.shape}")
        action, carry = self.batch(obs[None], jax.tree.map(lambda c: c[None], carry))
        return action[0], jax.tree.map(lambda c: c[0], carry)


def _act(module, normalize, params, obs_stats, weights, carry, obs):
    apply = functools.partial(weighted_mean, module, weights=weights)
    norm = normalize_observations(obs, obs_stats, normalize)
    carry, mean = policy_mean(apply, params["policy"], carry, norm, jnp.zeros(obs.shape[0], bool))
    return mean, carry


def locate(path: str | pathlib.Path, step: int | None) -> tuple[pathlib.Path, int | None]:
    """(run directory, step) from a run directory or a checkpoint step directory."""
    path = pathlib.Path(path)
    if path.parent.name == checkpoints.CHECKPOINT_DIR and path.name.isdigit():
        if step is not None and step != int(path.name):
            raise ConfigError(f"{str(path)!r} is checkpoint {path.name}, but step={step} was asked for")
        return path.parent.parent, int(path.name)
    return path, step


def abstract_policy_tree(config: Config, obs_size: int, action_size: int):
    """Shapes of the checkpoint's `policy` item: [S] seeds of params and obs stats."""
    module = make_policy(config, action_size)

    def one_seed(key):
        params = init_policy(module, key, obs_size)
        stats = running_statistics.init_state(specs.Array((obs_size,), jnp.float32))
        return {"params": {"policy": params, "log_std": jnp.zeros((action_size,))}, "obs_stats": stats}

    return jax.eval_shape(jax.vmap(one_seed), jax.random.split(jax.random.PRNGKey(0), config.seeds))


def load_seeds(path: str | pathlib.Path, step: int | None = None):
    """(config, step, policy tree with all seeds [S]) of a run directory or checkpoint step; of a
    merged run directory (`pi_jax.run.merge`), its parts' seeds, from their checkpoints."""
    run_dir, step = locate(path, step)
    config = load_run_config(run_dir)
    parts = part_dirs(run_dir)
    if parts is not None:
        return config, *_load_parts(parts, step)
    manager = checkpoints.open_existing(run_dir)
    try:
        step = checkpoints.step_to_restore(manager, step)
        try:
            meta = checkpoints.restore_meta(manager, step)
            abstract = abstract_policy_tree(config, meta["observation_size"], meta["action_size"])
            tree = checkpoints.restore_policy(manager, step, abstract)
        except checkpoints.CheckpointError as error:
            older = checkpoints.newest_readable(manager, before=step)
            if older is None:
                hint = "and no older checkpoint can be read"
            else:
                hint = f"the newest older checkpoint that reads back whole is update {older}"
                hint += f" (step={older}, or --step {older})"
            raise checkpoints.CheckpointError(f"{error}; {hint}") from None
    finally:
        manager.close()
    return config, step, tree


def _load_parts(parts: list[pathlib.Path], step: int | None):
    """(step, tree [S]) of a merged run: its parts' trees joined on the seed axis, all of one step."""
    for part in parts:
        if not part.is_dir():
            raise checkpoints.CheckpointError(
                f"{str(part)!r}, a part of this merged run, is not there: its checkpoints hold the policies"
            )
    loaded = [load_seeds(part, step) for part in parts]
    steps = sorted({part_step for _, part_step, _ in loaded})
    if len(steps) > 1:
        raise checkpoints.CheckpointError(
            f"the parts' latest checkpoints are of updates {', '.join(map(str, steps))}; give one step that all have"
        )
    return steps[0], jax.tree.map(lambda *seeds: jnp.concatenate(seeds), *(tree for _, _, tree in loaded))


def load_policy(
    path: str | pathlib.Path, seed: int | None = None, step: int | None = None, branch: str = ALL
) -> Policy:
    """The trained policy of `seed` (default: the run's first) from a run directory (latest
    checkpoint) or one checkpoint step."""
    config, step, tree = load_seeds(path, step)
    index = config.seed_index(config.first_seed if seed is None else seed)
    one = jax.tree.map(lambda x: x[index], tree)
    return Policy(config, one["params"], one["obs_stats"], branch=branch, step=step)
