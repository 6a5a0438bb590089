"""Saved policies run in Gymnasium itself (C MuJoCo, float64): `python -m pi_jax.evaluate RUN --gymnasium`.

Each seed's policy (`load_policy`, deterministic) acts in `episodes` copies of
`gymnasium.make(task_id)` side by side, one batched policy call per step; an episode's return is
Gymnasium's undiscounted sum of rewards until it terminates or is truncated, and the actions
are clipped to Gymnasium's action space as in training. A run on a brax task is run in the
Gymnasium task of the same name (`brax-hopper` in Hopper-v5) where the two have the same
observation and action sizes, to measure how far brax's task is from Gymnasium's.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pi_jax.config import GYMNASIUM_TASKS, Config, ConfigError, paper_task


def gymnasium_id(config: Config) -> str:
    """The Gymnasium task a run's policies are run in; ConfigError if it has none."""
    if config.env in GYMNASIUM_TASKS:
        return config.env
    match = [t for t in GYMNASIUM_TASKS if paper_task(t) == paper_task(config.env)]
    if not match:
        raise ConfigError(f"--gymnasium: the run's task {config.env!r} has no Gymnasium version here")
    return match[0]


def policy_returns(policy, task_id: str, episodes: int, seed: int) -> np.ndarray:
    """float64 [episodes]: returns of `policy` in Gymnasium's `task_id`, episodes seeded seed, seed+1, ..."""
    import gymnasium

    envs = [gymnasium.make(task_id) for _ in range(episodes)]
    space = envs[0].action_space
    if space.shape != (policy.action_size,) or envs[0].observation_space.shape != (policy.observation_size,):
        raise ConfigError(
            f"--gymnasium: {task_id} has {envs[0].observation_space.shape[0]} observations and {space.shape[0]} "
            f"actions; the policy takes {policy.observation_size} and gives {policy.action_size}"
        )
    obs = np.stack([env.reset(seed=seed + i)[0] for i, env in enumerate(envs)])
    carry = policy.initial_carry(episodes)
    returns, running = np.zeros(episodes), np.ones(episodes, bool)
    while running.any():
        actions, carry = policy.batch(obs, carry)
        for i in np.flatnonzero(running):
            obs[i], reward, terminated, truncated, _ = envs[i].step(np.clip(actions[i], space.low, space.high))
            returns[i] += reward
            running[i] = not (terminated or truncated)
    for env in envs:
        env.close()
    return returns


def evaluate_in_gymnasium(run_dir, episodes: int, seeds: list[int], step: int | None) -> dict[str, Any]:
    """eval.json's "gymnasium" entry: per seed and over seeds, the mean return in Gymnasium."""
    import jax

    from pi_jax.evaluation.policy import Policy, load_seeds
    from pi_jax.run.metrics import over_seeds

    config, step, tree = load_seeds(run_dir, step)
    task_id = gymnasium_id(config)
    per_seed = {}
    for seed in seeds:
        index = config.seed_index(seed)
        one = jax.tree.map(lambda x, i=index: x[i], tree)
        policy = Policy(config, one["params"], one["obs_stats"], step=step)
        returns = policy_returns(policy, task_id, episodes, seed=10_000 * seed)
        per_seed[str(seed)] = {"mean": float(returns.mean()), "std": float(returns.std())}
    return {"task": task_id, **over_seeds(per_seed)}
