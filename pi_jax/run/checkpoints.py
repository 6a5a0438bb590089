"""Orbax checkpoints of a run: everything needed to continue, and the policy alone.

    RUN_DIR/checkpoints/<update>/
        train_state/   the whole TrainState of every seed (leading [S] axis): params,
                       optimizer state, normalisation statistics, environment states,
                       LSTM carries, episode counters, RNG keys, update counter
        policy/        {"params": policy params and log-std, "obs_stats": ...}, [S]:
                       what evaluation needs, restorable without building an env
        meta/          JSON: update, env steps per seed, sizes, the resolved config

Orbax writes each checkpoint into a temporary folder and renames it when complete,
so the latest step listed is always a whole checkpoint; the newest
`keep_checkpoints` are kept.
"""

from __future__ import annotations

import math
import pathlib
from typing import Any

import jax
import jax.numpy as jnp
import orbax.checkpoint as ocp

from pi_jax.config import Config
from pi_jax.errors import UserError, first_line
from pi_jax.run.directory import CHECKPOINT_DIR


class CheckpointError(UserError):
    """A checkpoint that is missing, unreadable or does not match; one line for the user."""


def checkpoint_dir(run_dir: str | pathlib.Path) -> pathlib.Path:
    return pathlib.Path(run_dir) / CHECKPOINT_DIR


def open_manager(run_dir: str | pathlib.Path, keep: int = 3, create: bool = True) -> ocp.CheckpointManager:
    return ocp.CheckpointManager(
        checkpoint_dir(run_dir).absolute(),
        options=ocp.CheckpointManagerOptions(max_to_keep=keep, create=create),
    )


def open_existing(run_dir: str | pathlib.Path) -> ocp.CheckpointManager:
    """The checkpoints of an existing run, read-only; CheckpointError if there are none."""
    if not checkpoint_dir(run_dir).is_dir():
        raise CheckpointError(f"no checkpoint in {checkpoint_dir(run_dir)}")
    return open_manager(run_dir, create=False)


def policy_tree(state) -> dict[str, Any]:
    """The part of a TrainState a deployed policy needs ([S] leading axis)."""
    return {
        "params": {"policy": state.params["policy"], "log_std": state.params["log_std"]},
        "obs_stats": state.obs_stats,
    }


def _flat(tree) -> dict[str, Any]:
    """{leaf index: leaf} without zero-size leaves (orbax refuses them; MJX has some)."""
    leaves = jax.tree.leaves(tree)
    return {f"{i:05d}": leaf for i, leaf in enumerate(leaves) if math.prod(leaf.shape) > 0}


def _unflat(flat: dict[str, Any], abstract_tree):
    """Inverse of `_flat` into the structure of `abstract_tree`; zero-size leaves come back empty."""
    leaves, treedef = jax.tree.flatten(abstract_tree)
    restored = [
        flat[f"{i:05d}"] if math.prod(leaf.shape) > 0 else jnp.zeros(leaf.shape, leaf.dtype)
        for i, leaf in enumerate(leaves)
    ]
    return jax.tree.unflatten(treedef, restored)


def save(manager: ocp.CheckpointManager, state, config: Config, obs_size: int, action_size: int) -> int:
    """Saves `state` (all seeds) under its update count; returns that step. Blocks until written."""
    host_state = jax.device_get(state)  # numpy: a checkpoint never depends on the devices it came from
    step = int(host_state.update_count[0])
    meta = {
        "update": step,
        "env_steps_per_seed": step * config.steps_per_update,
        "observation_size": obs_size,
        "action_size": action_size,
        "config": config.to_dict(),
    }
    manager.save(
        step,
        args=ocp.args.Composite(
            train_state=ocp.args.StandardSave(_flat(host_state)),
            policy=ocp.args.StandardSave(_flat(policy_tree(host_state))),
            meta=ocp.args.JsonSave(meta),
        ),
        force=True,
    )
    manager.wait_until_finished()
    return step


def _restore(manager: ocp.CheckpointManager, step: int, **items) -> dict[str, Any]:
    try:
        return manager.restore(step, args=ocp.args.Composite(**items))
    except Exception as error:  # orbax raises many types for a damaged checkpoint
        reason = first_line(error)
        where = checkpoint_dir_of(manager) / str(step)
        raise CheckpointError(f"checkpoint {where} cannot be read ({type(error).__name__}: {reason[:200]})") from None


def checkpoint_dir_of(manager: ocp.CheckpointManager) -> pathlib.Path:
    return pathlib.Path(str(manager.directory))


def step_to_restore(manager: ocp.CheckpointManager, step: int | None) -> int:
    """The requested step, or the latest one; a clear error if there is none."""
    steps = manager.all_steps()
    where = checkpoint_dir_of(manager)
    if not steps:
        raise CheckpointError(f"no checkpoint in {where}")
    if step is None:
        return max(steps)
    if step not in steps:
        raise CheckpointError(
            f"no checkpoint for update {step} in {where}; saved: {', '.join(map(str, sorted(steps)))}"
        )
    return step


def check_readable(manager: ocp.CheckpointManager, step: int) -> dict[str, Any]:
    """Reads every item of checkpoint `step` back (as saved, without a target) and returns
    its meta; CheckpointError if one is missing or damaged."""
    return _restore(
        manager,
        step,
        train_state=ocp.args.StandardRestore(),
        policy=ocp.args.StandardRestore(),
        meta=ocp.args.JsonRestore(),
    )["meta"]


def readable(manager: ocp.CheckpointManager, step: int) -> bool:
    try:
        check_readable(manager, step)
    except CheckpointError:
        return False
    return True


def newest_readable(manager: ocp.CheckpointManager, before: int) -> int | None:
    """The newest checkpoint older than update `before` that reads back whole; None if none does."""
    return next((s for s in sorted(manager.all_steps(), reverse=True) if s < before and readable(manager, s)), None)


def discard_after(run_dir: str | pathlib.Path, step: int) -> list[int]:
    """Moves the checkpoints newer than `step` to RUN_DIR/discarded_checkpoints/ (a run
    continued from `step` would overwrite them); returns their updates. Nothing is deleted."""
    source = checkpoint_dir(run_dir)
    newer = sorted(int(p.name) for p in source.iterdir() if p.name.isdigit() and int(p.name) > step)
    target = pathlib.Path(run_dir) / "discarded_checkpoints"
    for update in newer:
        target.mkdir(exist_ok=True)
        destination, copy = target / str(update), 1
        while destination.exists():  # discarded twice: keep both
            destination, copy = target / f"{update}.{copy}", copy + 1
        (source / str(update)).rename(destination)
    return newer


def restore_meta(manager: ocp.CheckpointManager, step: int) -> dict[str, Any]:
    return _restore(manager, step, meta=ocp.args.JsonRestore())["meta"]


def restore_train_state(manager: ocp.CheckpointManager, step: int, abstract_state):
    """Restores the whole TrainState into the structure of `abstract_state` (from eval_shape)."""
    flat = _restore(manager, step, train_state=ocp.args.StandardRestore(_flat(abstract_state)))
    return _unflat(flat["train_state"], abstract_state)


def restore_policy(manager: ocp.CheckpointManager, step: int, abstract_tree) -> dict[str, Any]:
    flat = _restore(manager, step, policy=ocp.args.StandardRestore(_flat(abstract_tree)))
    return _unflat(flat["policy"], abstract_tree)
