"""Is an MJX task Gymnasium's? One env step from the states Gymnasium itself visits, compared.

1. `visited_transitions` runs `gymnasium.make(task_id)` (C MuJoCo, float64) with uniformly
   random actions over several episodes (resetting when one ends, so falls and contacts are
   included) and records, for every step, the state it started from (qpos, qvel and MuJoCo's
   solver warm start) with the action, and what Gymnasium returned: observation, reward,
   terminated.
2. `mjx_one_steps` takes one env step of the MJX task from each recorded state with the same
   action (float32), vmapped.
3. `errors` gives the largest and the median |difference| of each quantity.

Before each recorded step `mj_forward` is called on Gymnasium's data: it changes no state,
only brings the derived quantities (body positions, used by Ant's and Humanoid's forward
reward) to the state the step starts from, as an MJX state built from qpos and qvel has them.
Inside an episode both sides read them as the previous step left them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

QUANTITIES = ("obs", "reward", "terminated", "qpos", "qvel")


class Transitions(NamedTuple):
    """[N, ...] arrays, one row per env step: where it started, and what came out."""

    qpos: np.ndarray
    qvel: np.ndarray
    qacc_warmstart: np.ndarray
    action: np.ndarray
    next_obs: np.ndarray
    next_qpos: np.ndarray
    next_qvel: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray


def visited_transitions(task_id: str, steps: int, seed: int = 0) -> Transitions:
    """`steps` transitions of Gymnasium's `task_id` under uniform random actions."""
    import gymnasium
    import mujoco

    env = gymnasium.make(task_id)
    env.action_space.seed(seed)
    model, data = env.unwrapped.model, env.unwrapped.data
    env.reset(seed=seed)
    rows = []
    for _ in range(steps):
        mujoco.mj_forward(model, data)
        start = (data.qpos.copy(), data.qvel.copy(), data.qacc_warmstart.copy())
        action = env.action_space.sample()
        obs, reward, terminated, truncated, _ = env.step(action)
        rows.append((*start, action, obs, data.qpos.copy(), data.qvel.copy(), reward, terminated))
        if terminated or truncated:
            env.reset()
    env.close()
    return Transitions(*(np.array(column) for column in zip(*rows)))


def mjx_one_steps(task, transitions: Transitions) -> dict[str, np.ndarray]:
    """One MJX env step of `task` (a `MujocoTask`) from each transition's start, vmapped."""
    import jax
    import jax.numpy as jnp
    from brax.envs.base import State

    def one_step(qpos, qvel, warmstart, action):
        data = task.pipeline_init(qpos, qvel).replace(qacc_warmstart=warmstart)
        zero = jnp.zeros(())
        state = task.step(State(data, task.observation(data), zero, zero), action)
        physics = state.pipeline_state
        return {
            "obs": state.obs,
            "reward": state.reward,
            "terminated": state.done > 0.5,
            "qpos": physics.qpos,
            "qvel": physics.qvel,
        }

    f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    t = transitions
    out = jax.jit(jax.vmap(one_step))(f32(t.qpos), f32(t.qvel), f32(t.qacc_warmstart), f32(t.action))
    return {k: np.asarray(v) for k, v in out.items()}


class Error(NamedTuple):
    """|MJX - Gymnasium| of one quantity over all transitions (for obs: over all entries too)."""

    max: float
    median: float
    worst_row: int


def errors(transitions: Transitions, mjx_out: dict[str, np.ndarray]) -> dict[str, Error]:
    """Per quantity of `QUANTITIES`: the largest and median absolute difference, and where the
    largest is. `terminated` counts disagreements as 1."""
    reference = {
        "obs": transitions.next_obs,
        "reward": transitions.reward,
        "terminated": transitions.terminated,
        "qpos": transitions.next_qpos,
        "qvel": transitions.next_qvel,
    }
    result = {}
    for name in QUANTITIES:
        diff = np.abs(np.asarray(mjx_out[name], np.float64) - np.asarray(reference[name], np.float64))
        per_row = diff.reshape(len(diff), -1).max(axis=1)
        result[name] = Error(float(per_row.max()), float(np.median(diff)), int(per_row.argmax()))
    return result
