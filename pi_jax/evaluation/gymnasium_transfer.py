"""Saved policies run in Gymnasium itself (C MuJoCo, float64): `python -m pi_jax.evaluate RUN --gymnasium`.

Each seed's policy (`load_policy`, deterministic) acts in `episodes` copies of
`gymnasium.make(task_id)` side by side, one batched policy call per step; an episode's return is
Gymnasium's undiscounted sum of rewards until it terminates or is truncated, and the actions
are clipped to Gymnasium's action space as in training.

On a Gymnasium task, episode i of a seed starts in Gymnasium from the very state (qpos, qvel)
that episode i of the program's own evaluation starts from (`program_starts`): the two
evaluations are paired. A run on C MuJoCo, whose physics is Gymnasium's bit for bit, then plays
the same episodes in Gymnasium, return for return (`tests/test_c_physics.py`); a run in MJX
measures what its policy keeps on Gymnasium's physics from the same starts. A run on a brax task
is run in the Gymnasium task of the same name (`brax-hopper` in Hopper-v5) where the two have
the same observation and action sizes, from Gymnasium's own resets (brax's model is another),
to measure how far brax's task is from Gymnasium's.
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


PROGRAM_STARTS, GYMNASIUM_RESETS = "the program's reset states", "Gymnasium's own resets"
"""Where the Gymnasium episodes start (eval.json's "starts")."""


def program_starts(config: Config, seeds: list[int], episodes: int) -> dict[int, tuple] | None:
    """{seed: (qpos [episodes, nq], qvel [episodes, nv]) float64}: the states the program's evaluation
    episodes of each seed start from (`pi_jax.evaluation.episodes.reset_states`); None on a brax
    task, whose model is not Gymnasium's. On C MuJoCo the float64 state itself, in MJX its float32."""
    import jax

    from pi_jax.evaluation.episodes import evaluation_keys, reset_states
    from pi_jax.tasks.c_physics import rows_as_float64
    from pi_jax.tasks.envs import Env
    from pi_jax.tasks.mujoco_task import MujocoTask

    env = Env.from_config(config)
    if not isinstance(env.brax_env, MujocoTask):
        return None
    data = jax.jit(jax.vmap(lambda key: reset_states(env, key, episodes)))(evaluation_keys(seeds)).core.pipeline_state
    nq, nv = env.brax_env.mj_model.nq, env.brax_env.mj_model.nv
    if env.physics == "mujoco":  # the mjSTATE_INTEGRATION row: time, qpos, qvel, ...
        rows = rows_as_float64(np.asarray(data.rows))
        qpos, qvel = rows[..., 1 : 1 + nq], rows[..., 1 + nq : 1 + nq + nv]
    else:
        qpos, qvel = np.asarray(data.qpos, np.float64), np.asarray(data.qvel, np.float64)
    return {seed: (qpos[i], qvel[i]) for i, seed in enumerate(seeds)}


def policy_returns(policy, task_id: str, episodes: int, seed: int, starts: tuple | None = None) -> np.ndarray:
    """float64 [episodes]: returns of `policy` in Gymnasium's `task_id`, episodes seeded seed, seed+1, ...,
    each started from `starts` (qpos [episodes, nq], qvel [episodes, nv]) where given."""
    import gymnasium

    envs = [gymnasium.make(task_id) for _ in range(episodes)]
    space = envs[0].action_space
    if space.shape != (policy.action_size,) or envs[0].observation_space.shape != (policy.observation_size,):
        raise ConfigError(
            f"--gymnasium: {task_id} has {envs[0].observation_space.shape[0]} observations and {space.shape[0]} "
            f"actions; the policy takes {policy.observation_size} and gives {policy.action_size}"
        )
    obs = np.stack([env.reset(seed=seed + i)[0] for i, env in enumerate(envs)])
    if starts is not None:
        for i, env in enumerate(envs):
            env.unwrapped.set_state(starts[0][i], starts[1][i])
            obs[i] = env.unwrapped._get_obs()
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
    starts = program_starts(config, seeds, episodes)
    per_seed = {}
    for seed in seeds:
        index = config.seed_index(seed)
        one = jax.tree.map(lambda x, i=index: x[i], tree)
        policy = Policy(config, one["params"], one["obs_stats"], step=step)
        returns = policy_returns(
            policy, task_id, episodes, seed=10_000 * seed, starts=None if starts is None else starts[seed]
        )
        per_seed[str(seed)] = {"mean": float(returns.mean()), "std": float(returns.std())}
    return {"task": task_id, "starts": GYMNASIUM_RESETS if starts is None else PROGRAM_STARTS, **over_seeds(per_seed)}
