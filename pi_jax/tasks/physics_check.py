"""Are MJX's solver settings faithful? MJX against C MuJoCo on the same model.

MJX runs its line search as a fixed-length loop: under `vmap` every environment
pays for all `opt.ls_iterations` evaluations (MuJoCo's default is 50), while C
MuJoCo stops as soon as the search converges. Fewer iterations are only
acceptable if the physics stays what C MuJoCo computes. This module measures that:

1. It rolls out C MuJoCo (float64, the model's own settings) for `steps` env
   steps of random actions in [-1, 1], with the task's `n_frames` substeps per
   env step. The random actions make the body fall and touch the floor, so
   the states include contact.
2. One-step error: from every visited state it takes one env step with MJX at
   each `ls_iterations` and compares it with C MuJoCo's step from the same state
   (both starting the solver cold). The error is the largest |difference| in
   qpos and qvel, over all states.
3. Open-loop drift: it replays the same actions in MJX from the same start and
   gives the largest qpos difference from C MuJoCo over the whole trajectory.
   Contact dynamics are chaotic, so this grows for any setting, 50 included;
   what matters is that a smaller setting does not grow it more.
4. The one-step qvel difference from MJX at the first setting compared (give
   MuJoCo's default, 50, first): zero means the setting changes nothing at all.

`compare` returns one `Comparison` per setting; `python -m pi_jax.physics_check` prints them as
a table and can write JSON, and `tests/test_physics_check.py` checks the trainer's default
against its reference on hopper.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Comparison(NamedTuple):
    """How one MJX setting compares with C MuJoCo over one trajectory."""

    ls_iterations: int
    one_step_qpos: float
    """Largest |qpos difference| after one env step from the same state."""
    one_step_qvel: float
    """Largest |qvel difference| after one env step from the same state."""
    drift_qpos: float
    """Largest |qpos difference| over the open-loop replay of the whole trajectory."""
    one_step_qvel_vs_first: float
    """Largest |qvel difference| after one env step from MJX at the first setting compared."""


def c_model_like(mjx_model):
    """The C MuJoCo model of a brax/MJX model, with the solver options brax changed copied over.

    brax sets some tasks' solver options on the MJX model only (ant and humanoid: one Newton
    iteration, Euler damping off), so the C model must get them too. The line search is
    left at C MuJoCo's own setting: C stops as soon as it converges.
    """
    import copy

    mj_model = copy.copy(mjx_model.mj_model)
    mj_model.opt.iterations = int(mjx_model.opt.iterations)
    mj_model.opt.disableflags = int(mjx_model.opt.disableflags)
    return mj_model


def c_env_step(mj_model, data, action: np.ndarray, n_frames: int) -> None:
    """One env step of C MuJoCo in place: `n_frames` physics steps at `action`."""
    import mujoco

    data.ctrl[:] = action
    for _ in range(n_frames):
        mujoco.mj_step(mj_model, data)


def c_mujoco_rollout(
    mj_model, qpos0: np.ndarray, qvel0: np.ndarray, actions: np.ndarray, n_frames: int
) -> tuple[np.ndarray, np.ndarray]:
    """C MuJoCo states along a rollout: (qpos [T+1, nq], qvel [T+1, nv]); `actions` [T, nu]."""
    import mujoco

    data = mujoco.MjData(mj_model)
    data.qpos[:], data.qvel[:] = qpos0, qvel0
    qpos, qvel = [data.qpos.copy()], [data.qvel.copy()]
    for action in actions:
        c_env_step(mj_model, data, action, n_frames)
        qpos.append(data.qpos.copy())
        qvel.append(data.qvel.copy())
    return np.array(qpos), np.array(qvel)


def c_mujoco_one_steps(
    mj_model, qpos: np.ndarray, qvel: np.ndarray, actions: np.ndarray, n_frames: int
) -> tuple[np.ndarray, np.ndarray]:
    """One cold-started C MuJoCo env step from each state [T, ...]: (qpos [T, nq], qvel [T, nv])."""
    import mujoco

    next_qpos, next_qvel = [], []
    for q, qd, action in zip(qpos, qvel, actions):
        data = mujoco.MjData(mj_model)
        data.qpos[:], data.qvel[:] = q, qd
        c_env_step(mj_model, data, action, n_frames)
        next_qpos.append(data.qpos.copy())
        next_qvel.append(data.qvel.copy())
    return np.array(next_qpos), np.array(next_qvel)


def mjx_env_step(brax_env, model, pipeline_state, action):
    """One env step of brax's MJX pipeline with `model`: `n_frames` physics steps at `action`
    (with C MuJoCo's capsule-plane contact frames where the task has them, as a `MujocoTask`)."""
    import contextlib

    import jax

    from pi_jax.tasks.c_contact_frames import c_contact_frames
    from pi_jax.tasks.mujoco_task import MujocoTask

    def physics_step(state, _):
        return brax_env._pipeline.step(model, state, action), None

    with c_contact_frames() if isinstance(brax_env, MujocoTask) else contextlib.nullcontext():
        return jax.lax.scan(physics_step, pipeline_state, None, brax_env._n_frames)[0]


def compare(task: str, ls_iterations: list[int], steps: int = 200, seed: int = 0) -> list[Comparison]:
    """MJX at each line-search setting against C MuJoCo on `task` (see the module doc)."""
    import jax
    import jax.numpy as jnp

    from pi_jax.config import is_brax_task
    from pi_jax.tasks.envs import Env

    env = Env(task, "mjx", physics=None if is_brax_task(task) else "mjx")  # the check is of MJX
    brax_env = env.brax_env
    n_frames = brax_env._n_frames
    mj_model = c_model_like(brax_env.sys)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, (steps, env.action_size))
    # Jitted: brax's reset run eagerly, op by op, took 30 s on hopper (5.8 s jitted, same state).
    start = jax.device_get(jax.jit(brax_env.reset)(jax.random.PRNGKey(seed)).pipeline_state)
    qpos, qvel = c_mujoco_rollout(
        mj_model, np.asarray(start.qpos, np.float64), np.asarray(start.qvel, np.float64), actions, n_frames
    )
    reference_qpos, reference_qvel = c_mujoco_one_steps(mj_model, qpos[:-1], qvel[:-1], actions, n_frames)

    results, first_qvel = [], None
    for iterations in ls_iterations:
        model = env.physics_model(iterations)

        def one_step(q, qd, action, model=model):
            state = mjx_env_step(brax_env, model, brax_env._pipeline.init(model, q, qd), action)
            return state.qpos, state.qvel

        def replay(q, qd, actions, model=model):
            def step(state, action):
                state = mjx_env_step(brax_env, model, state, action)
                return state, state.qpos

            return jax.lax.scan(step, brax_env._pipeline.init(model, q, qd), actions)[1]

        f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
        one_qpos, one_qvel = jax.jit(jax.vmap(one_step))(f32(qpos[:-1]), f32(qvel[:-1]), f32(actions))
        drift = jax.jit(replay)(f32(qpos[0]), f32(qvel[0]), f32(actions))
        one_qvel = np.asarray(one_qvel)
        first_qvel = one_qvel if first_qvel is None else first_qvel
        results.append(
            Comparison(
                ls_iterations=iterations,
                one_step_qpos=float(np.abs(np.asarray(one_qpos) - reference_qpos).max()),
                one_step_qvel=float(np.abs(np.asarray(one_qvel) - reference_qvel).max()),
                drift_qpos=float(np.abs(np.asarray(drift) - qpos[1:]).max()),
                one_step_qvel_vs_first=float(np.abs(one_qvel - first_qvel).max()),
            )
        )
    return results
