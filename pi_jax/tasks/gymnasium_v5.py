"""The paper's seven MuJoCo tasks as Gymnasium v5 defines them, in MJX.

Each class follows `gymnasium/envs/mujoco/<task>_v5.py` (gymnasium 1.x) with its default
arguments: the same XML file, read from the installed `gymnasium` package (never a copy), the
same frame skip, observation, reward terms and weights, healthy ranges, reset noise and time
limit. `tests/test_gymnasium_tasks.py` checks each against `gymnasium.make(...)` step by step.

On C MuJoCo (`physics: mujoco`) they run Gymnasium's models as they are. MJX cannot run one as
written: humanoid.xml asks for MuJoCo's PGS solver, which MJX lacks, so there it runs MuJoCo's
default, Newton (`mujoco_task.mjx_runnable`). Both solve the same convex problem for the
constraint forces (MuJoCo's computation chapter), so at convergence they agree;
`python -m pi_jax.physics_check --env Humanoid-v5` measures how closely.
"""

from __future__ import annotations

import functools
import importlib.resources
import pathlib

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

from pi_jax.tasks.mujoco_task import MujocoTask


def gymnasium_asset(name: str) -> pathlib.Path:
    """The path of one of Gymnasium's MuJoCo XML files, in the installed package."""
    path = importlib.resources.files("gymnasium") / "envs" / "mujoco" / "assets" / name
    if not path.is_file():
        raise FileNotFoundError(f"gymnasium has no MuJoCo asset {name!r} (looked in {path.parent})")
    return pathlib.Path(str(path))


@functools.cache
def gymnasium_model(name: str) -> mujoco.MjModel:
    """Gymnasium's model `name`, as `gymnasium.make` loads it (not to be changed: it is shared)."""
    return mujoco.MjModel.from_xml_path(str(gymnasium_asset(name)))


def _in_open_range(x: jax.Array, bounds: tuple[float, float]) -> jax.Array:
    return jnp.logical_and(bounds[0] < x, x < bounds[1])


def _in_closed_range(x: jax.Array, bounds: tuple[float, float]) -> jax.Array:
    return jnp.logical_and(bounds[0] <= x, x <= bounds[1])


def _control_cost(weight: float, action: jax.Array) -> jax.Array:
    return -weight * jnp.sum(jnp.square(action))


class _Planar(MujocoTask):
    """Hopper, Walker2d, HalfCheetah: x runs forward; the observation drops qpos[0] and, for the
    two walkers, clips qvel to +-10."""

    forward_reward_weight = 1.0
    ctrl_cost_weight = 1e-3
    healthy_reward = 1.0
    velocity_clip: float | None = 10.0

    def observation(self, data: mjx.Data) -> jax.Array:
        qvel = data.qvel if self.velocity_clip is None else jnp.clip(data.qvel, -self.velocity_clip, self.velocity_clip)
        return jnp.concatenate([data.qpos[1:], qvel])

    def reward_terms(self, before, after, action):
        x_velocity = (after.qpos[0] - before.qpos[0]) / self.dt
        terms = {"reward_forward": self.forward_reward_weight * x_velocity}
        if self.terminates:
            terms["reward_survive"] = self.healthy_reward * self.is_healthy(after)
        terms["reward_ctrl"] = _control_cost(self.ctrl_cost_weight, action)
        return terms


class Hopper(_Planar):
    """Hopper-v5: 11 observations, 3 actions."""

    terminates = True
    reset_noise_scale = 5e-3
    healthy_state_range = (-100.0, 100.0)
    healthy_z_range = (0.7, float("inf"))
    healthy_angle_range = (-0.2, 0.2)

    def __init__(self):
        super().__init__(gymnasium_model("hopper.xml"), frame_skip=4)

    def is_healthy(self, data):
        state = jnp.concatenate([data.qpos, data.qvel])[2:]
        return (
            jnp.all(_in_open_range(state, self.healthy_state_range))
            & _in_open_range(data.qpos[1], self.healthy_z_range)
            & _in_open_range(data.qpos[2], self.healthy_angle_range)
        )


class Walker2d(_Planar):
    """Walker2d-v5 (walker2d_v5.xml: both feet with the same friction): 17 observations, 6 actions."""

    terminates = True
    reset_noise_scale = 5e-3
    healthy_z_range = (0.8, 2.0)
    healthy_angle_range = (-1.0, 1.0)

    def __init__(self):
        super().__init__(gymnasium_model("walker2d_v5.xml"), frame_skip=4)

    def is_healthy(self, data):
        return _in_open_range(data.qpos[1], self.healthy_z_range) & _in_open_range(
            data.qpos[2], self.healthy_angle_range
        )


class HalfCheetah(_Planar):
    """HalfCheetah-v5: 17 observations, 6 actions; never terminates."""

    ctrl_cost_weight = 0.1
    reset_noise_scale = 0.1
    normal_velocity_noise = True
    velocity_clip = None

    def __init__(self):
        super().__init__(gymnasium_model("half_cheetah.xml"), frame_skip=5)


class Swimmer(MujocoTask):
    """Swimmer-v5: 8 observations, 2 actions; never terminates."""

    forward_reward_weight = 1.0
    ctrl_cost_weight = 1e-4
    reset_noise_scale = 0.1

    def __init__(self):
        super().__init__(gymnasium_model("swimmer.xml"), frame_skip=4)

    def observation(self, data):
        return jnp.concatenate([data.qpos[2:], data.qvel])

    def reward_terms(self, before, after, action):
        x_velocity = (after.qpos[0] - before.qpos[0]) / self.dt
        return {
            "reward_forward": self.forward_reward_weight * x_velocity,
            "reward_ctrl": _control_cost(self.ctrl_cost_weight, action),
        }


class Reacher(MujocoTask):
    """Reacher-v5: 10 observations, 2 actions, 50-step episodes; never terminates."""

    time_limit = 50
    derived_fields = ("xpos",)
    reward_dist_weight = 1.0
    reward_control_weight = 1.0

    def __init__(self):
        model = gymnasium_model("reacher.xml")
        super().__init__(model, frame_skip=2)
        self._fingertip = model.body("fingertip").id
        self._target = model.body("target").id

    def initial_state(self, key):
        k_qpos, k_goal, k_qvel = jax.random.split(key, 3)
        qpos = self.init_qpos + jax.random.uniform(k_qpos, self.init_qpos.shape, minval=-0.1, maxval=0.1)
        qvel = self.init_qvel + jax.random.uniform(k_qvel, self.init_qvel.shape, minval=-0.005, maxval=0.005)
        return qpos.at[-2:].set(_goal_in_disc(k_goal)), qvel.at[-2:].set(0.0)

    def _fingertip_to_target(self, data):
        return data.xpos[self._fingertip] - data.xpos[self._target]

    def observation(self, data):
        theta = data.qpos[:2]
        return jnp.concatenate(
            [jnp.cos(theta), jnp.sin(theta), data.qpos[2:], data.qvel[:2], self._fingertip_to_target(data)[:2]]
        )

    def reward_terms(self, before, after, action):
        return {
            "reward_dist": -self.reward_dist_weight * jnp.linalg.norm(self._fingertip_to_target(after)),
            "reward_ctrl": -self.reward_control_weight * jnp.sum(jnp.square(action)),
        }


def _goal_in_disc(key: jax.Array, radius: float = 0.2) -> jax.Array:
    """float32 [2]: Reacher's goal, drawn as Gymnasium draws it: uniform in the square of side
    2 * radius until it falls inside the disc (so uniform in the disc)."""

    def draw(carry):
        key, _ = carry
        key, sub = jax.random.split(key)
        return key, jax.random.uniform(sub, (2,), minval=-radius, maxval=radius)

    outside = lambda carry: jnp.linalg.norm(carry[1]) >= radius  # noqa: E731
    return jax.lax.while_loop(outside, draw, draw((key, jnp.zeros(2))))[1]


class Ant(MujocoTask):
    """Ant-v5: 105 observations (qpos[2:], qvel, clipped contact forces of bodies 1..13), 8 actions."""

    terminates = True
    derived_fields = ("xpos", "cfrc_ext")
    forward_reward_weight = 1.0
    ctrl_cost_weight = 0.5
    contact_cost_weight = 5e-4
    healthy_reward = 1.0
    healthy_z_range = (0.2, 1.0)
    contact_force_range = (-1.0, 1.0)
    reset_noise_scale = 0.1
    normal_velocity_noise = True
    main_body = 1

    def __init__(self):
        super().__init__(gymnasium_model("ant.xml"), frame_skip=5)

    def _contact_forces(self, data):
        return jnp.clip(data.cfrc_ext, *self.contact_force_range)

    def is_healthy(self, data):
        state = jnp.concatenate([data.qpos, data.qvel])
        return jnp.all(jnp.isfinite(state)) & _in_closed_range(state[2], self.healthy_z_range)

    def observation(self, data):
        return jnp.concatenate([data.qpos[2:], data.qvel, self._contact_forces(data)[1:].ravel()])

    def reward_terms(self, before, after, action):
        x_velocity = (after.xpos[self.main_body, 0] - before.xpos[self.main_body, 0]) / self.dt
        return {
            "reward_forward": self.forward_reward_weight * x_velocity,
            "reward_survive": self.healthy_reward * self.is_healthy(after),
            "reward_ctrl": _control_cost(self.ctrl_cost_weight, action),
            "reward_contact": -self.contact_cost_weight * jnp.sum(jnp.square(self._contact_forces(after))),
        }


class Humanoid(MujocoTask):
    """Humanoid-v5: 348 observations (qpos[2:], qvel, cinert, cvel, actuator forces, contact
    forces), 17 actions in [-0.4, 0.4]; on MJX humanoid.xml's PGS solver runs as Newton (module docstring)."""

    terminates = True
    derived_fields = ("xipos", "cinert", "cvel", "qfrc_actuator", "cfrc_ext", "ctrl")
    forward_reward_weight = 1.25
    ctrl_cost_weight = 0.1
    contact_cost_weight = 5e-7
    contact_cost_max = 10.0
    healthy_reward = 5.0
    healthy_z_range = (1.0, 2.0)
    reset_noise_scale = 1e-2

    def __init__(self):
        model = gymnasium_model("humanoid.xml")
        super().__init__(model, frame_skip=5)
        self._mass = jnp.asarray(model.body_mass, jnp.float32)

    def _mass_center_x(self, data):
        return jnp.dot(self._mass, data.xipos[:, 0]) / jnp.sum(self._mass)

    def is_healthy(self, data):
        return _in_open_range(data.qpos[2], self.healthy_z_range)

    def observation(self, data):
        return jnp.concatenate(
            [
                data.qpos[2:],
                data.qvel,
                data.cinert[1:].ravel(),
                data.cvel[1:].ravel(),
                data.qfrc_actuator[6:],
                data.cfrc_ext[1:].ravel(),
            ]
        )

    def reward_terms(self, before, after, action):
        x_velocity = (self._mass_center_x(after) - self._mass_center_x(before)) / self.dt
        contact_cost = self.contact_cost_weight * jnp.sum(jnp.square(after.cfrc_ext))
        return {
            "reward_forward": self.forward_reward_weight * x_velocity,
            "reward_survive": self.healthy_reward * self.is_healthy(after),
            "reward_ctrl": _control_cost(self.ctrl_cost_weight, after.ctrl),
            "reward_contact": -jnp.minimum(contact_cost, self.contact_cost_max),
        }


TASKS: dict[str, type[MujocoTask]] = {
    "Hopper-v5": Hopper,
    "Walker2d-v5": Walker2d,
    "HalfCheetah-v5": HalfCheetah,
    "Ant-v5": Ant,
    "Humanoid-v5": Humanoid,
    "Reacher-v5": Reacher,
    "Swimmer-v5": Swimmer,
}
"""Gymnasium's id of each task, as `gymnasium.make` takes it."""
