"""A Gymnasium-style MuJoCo task in MJX: an XML model, a frame skip, and a reward written in JAX.

Gymnasium's `MujocoEnv.step` sets `data.ctrl` to the action, calls `mj_step` `frame_skip` times,
then `mj_rnePostConstraint` (which fills `cfrc_ext`, the contact forces on each body), and
computes the observation, reward and termination from the state before and after. `MujocoTask`
does the same in MJX, as a brax `PipelineEnv` (so `pi_jax.tasks.envs.Env`, rendering and the
physics check treat it like any brax task). A subclass says what is specific to its task:

    class Reach(MujocoTask):
        def __init__(self):
            super().__init__(mujoco.MjModel.from_xml_path("reach.xml"), frame_skip=2)

        def reward_terms(self, before, after, action):   # MJX data before and after the step
            return {"reward_ctrl": -jnp.sum(action**2), "reward_dist": -jnp.linalg.norm(...)}

and, where the defaults do not fit, `observation`, `is_healthy`, `initial_state` and
`time_limit`. The reward is the sum of the terms, which `metrics` also reports one by one.
A task that reads more of the physics than `qpos` and `qvel` (body positions, contact forces)
names those fields in `derived_fields`.

The same definition runs on C MuJoCo (`pi_jax.tasks.c_physics.CPhysics`), whose `CData` has
the same fields as MJX's `Data`; `first_state` and `next_state` are the part of reset and step
that both share. On MJX, a model asking for MuJoCo's PGS solver runs Newton (MJX has no PGS;
both solve the same convex problem), and capsule-plane contacts are framed as C MuJoCo frames
them (`pi_jax.tasks.c_contact_frames`).
"""

from __future__ import annotations

import copy
import warnings

import jax
import jax.numpy as jnp
import mujoco
from brax.envs.base import PipelineEnv, State
from brax.io import mjcf
from mujoco import mjx

from pi_jax.tasks.c_contact_frames import c_contact_frames


def mjx_runnable(model: mujoco.MjModel) -> mujoco.MjModel:
    """`model` as MJX can run it: a copy with the Newton solver where it asks for PGS."""
    if model.opt.solver != mujoco.mjtSolver.mjSOL_PGS:
        return model
    changed = copy.copy(model)
    changed.opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    return changed


class MujocoTask(PipelineEnv):
    """One MuJoCo task on MJX; episodes end when `is_healthy` turns false (if it can).

    The methods are pure functions of MJX `Data` (`before`/`after` one env step), for one
    environment; callers vmap.
    """

    time_limit: int = 1000
    """Steps before truncation (Gymnasium's TimeLimit `max_episode_steps`)."""
    terminates: bool = False
    """Whether the episode ends when `is_healthy` is false (Gymnasium: `terminate_when_unhealthy`)."""
    derived_fields: tuple[str, ...] = ()
    """The MjData fields besides qpos and qvel that observation, reward terms and health check
    read (`xpos`, `cfrc_ext`, ...): C MuJoCo gives out these (MJX computes all)."""
    reset_noise_scale: float = 0.0
    normal_velocity_noise: bool = False
    """Whether the reset adds `reset_noise_scale` times standard normal noise to qvel (HalfCheetah,
    Ant) instead of uniform noise in +-`reset_noise_scale`."""

    @property
    def reads_contact_forces(self) -> bool:
        """Whether observation or reward read `cfrc_ext` (it is in `derived_fields`): then each
        step ends with `rne_postconstraint`, as Gymnasium's ends with `mj_rnePostConstraint`
        (`mj_step` leaves `cfrc_ext` unfilled, on MJX and on C MuJoCo)."""
        return "cfrc_ext" in self.derived_fields

    def __init__(self, mj_model: mujoco.MjModel, frame_skip: int):
        self.mj_model = mj_model
        """The task's model as given: what C MuJoCo runs (MJX runs `mjx_runnable(mj_model)`)."""
        with warnings.catch_warnings():  # brax's notice that it is no longer maintained
            warnings.simplefilter("ignore", UserWarning)
            sys = mjcf.load_model(mjx_runnable(mj_model))
        super().__init__(sys, backend="mjx", n_frames=frame_skip)
        self.init_qpos = jnp.asarray(mj_model.qpos0, jnp.float32)
        self.init_qvel = jnp.zeros(mj_model.nv, jnp.float32)

    # ------------------------------------------------------------ what a task defines
    def initial_state(self, key: jax.Array) -> tuple[jax.Array, jax.Array]:
        """qpos [nq], qvel [nv] of a new episode: Gymnasium's reset, uniform noise on qpos and
        uniform (or, with `normal_velocity_noise`, normal) noise on qvel."""
        k1, k2 = jax.random.split(key)
        s = self.reset_noise_scale
        qpos = self.init_qpos + jax.random.uniform(k1, self.init_qpos.shape, minval=-s, maxval=s)
        if self.normal_velocity_noise:
            qvel = self.init_qvel + s * jax.random.normal(k2, self.init_qvel.shape)
        else:
            qvel = self.init_qvel + jax.random.uniform(k2, self.init_qvel.shape, minval=-s, maxval=s)
        return qpos, qvel

    def observation(self, data: mjx.Data) -> jax.Array:
        """float32 [obs]: by default qpos then qvel."""
        return jnp.concatenate([data.qpos, data.qvel])

    def reward_terms(self, before: mjx.Data, after: mjx.Data, action: jax.Array) -> dict[str, jax.Array]:
        """The named terms whose sum is the step's reward (costs negative)."""
        raise NotImplementedError

    def is_healthy(self, data: mjx.Data) -> jax.Array:
        """bool []: whether the state is one the episode may go on from."""
        return jnp.array(True)

    # ------------------------------------------------------------ the brax Env interface
    def pipeline_init(self, q, qd, act=None, ctrl=None):
        with c_contact_frames():
            return super().pipeline_init(q, qd, act, ctrl)

    def pipeline_step(self, pipeline_state, action):
        with c_contact_frames():
            return super().pipeline_step(pipeline_state, action)

    def reset(self, rng: jax.Array) -> State:
        qpos, qvel = self.initial_state(rng)
        # MJX's kinematics normalises free joints' quaternions in qpos; Gymnasium's reset leaves
        # qpos as drawn (noise included), and its first observation shows it
        return self.first_state(self.pipeline_init(qpos, qvel).replace(qpos=qpos, q=qpos))

    def step(self, state: State, action: jax.Array) -> State:
        before = state.pipeline_state
        after = self.pipeline_step(before, action)
        if self.reads_contact_forces:
            after = mjx.rne_postconstraint(self.sys, after)
        return self.next_state(state, before, after, action)

    # ------------------------------------------------------------ shared by MJX and C MuJoCo
    def first_state(self, data) -> State:
        """The brax `State` of a new episode whose physics (MJX `Data` or `CData`) is `data`."""
        zero = jnp.zeros(())
        terms = jax.eval_shape(self.reward_terms, data, data, jnp.zeros(self.action_size))
        metrics = {name: zero for name in terms}
        return State(data, self.observation(data), zero, zero, metrics)

    def next_state(self, state: State, before, after, action: jax.Array) -> State:
        """`state` after one env step whose physics went from `before` to `after`."""
        terms = self.reward_terms(before, after, action)
        reward = sum(terms.values())
        done = jnp.logical_and(self.terminates, jnp.logical_not(self.is_healthy(after)))
        return state.replace(
            pipeline_state=after,
            obs=self.observation(after),
            reward=reward,
            done=done.astype(jnp.float32),
            metrics=terms,
        )
