"""The environment layer: any task (Gymnasium's, brax's, a user's) behind a narrow, single-environment interface.

Everything else in pi_jax sees only `Env`: `reset(key) -> EnvState` and
`step(state, action) -> (EnvState, StepInfo)` for ONE environment (callers
vmap), plus `observation_size` and `action_size`. Changing the physics layer or
the batch layout must not touch the rest of the package.

Episodes end by termination (the task's own `done`, e.g. the hopper falls) or by
truncation (the time limit). Either way the environment resets itself inside
`step`: the returned state's `obs` is then the first observation of the next
episode, and `StepInfo.final_obs` the last one of the episode that ended, which
the learner needs to bootstrap a truncated episode.

Automatic reset restarts from a stored reset state (as brax's AutoResetWrapper
does, so no reset is computed per step); `resample_reset` draws a fresh one and
is called once per rollout, so starts stay random at the cost of one reset per
environment per update.
"""

from __future__ import annotations

import functools
import inspect
import types
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pi_jax.console import quiet  # noqa: F401  (before brax: drops known, harmless messages)

# isort: split
from flax import struct

from pi_jax.config import BACKENDS, PHYSICS, ConfigError, canonical_task, default_physics, task_backend
from pi_jax.tasks import mujoco_warnings
from pi_jax.tasks.mujoco_task import MujocoTask
from pi_jax.tasks.registry import make_task


class _NumpyWithClipBounds(types.ModuleType):
    """jax.numpy, but `clip` also takes the a_min/a_max keywords that jax 0.10 removed."""

    def __getattr__(self, name: str):
        return getattr(jnp, name)

    @staticmethod
    def clip(x, a_min=None, a_max=None, **bounds):
        return jnp.clip(x, bounds.pop("min", a_min), bounds.pop("max", a_max), **bounds)


def _let_brax_fluid_run_on_jax_0_10() -> None:
    """brax 0.14.2's fluid forces (swimmer is the one task that has them) call
    `jnp.clip(x, a_min=1e-12)`, which raises a TypeError on jax >= 0.10; the module alone gets
    a jax.numpy that accepts it. No other brax module passes a_min or a_max."""
    import brax.fluid

    if "a_min" not in inspect.signature(jnp.clip).parameters:
        brax.fluid.jp = _NumpyWithClipBounds("jax.numpy")


_let_brax_fluid_run_on_jax_0_10()


class _ModelWithUniformSolmix:
    """A read-only view of an MjModel that also answers `geom_solmix`: 1 for every geom."""

    def __init__(self, model):
        self._model = model

    def __getattr__(self, name: str):
        if name == "geom_solmix":
            return np.ones(self._model.ngeom)
        return getattr(self._model, name)


def _let_brax_validate_models_of_mujoco_4_1() -> None:
    """brax 0.14.2's `mjcf.validate_model` refuses a model whose geoms mix their contact
    parameters unequally, reading `MjModel.geom_solmix`, a field MuJoCo 4.1 removed (brax-swimmer,
    on brax's `generalized` pipeline, fails with an AttributeError). Without the field there is
    nothing to mix unequally, so the check is given a view in which every geom's solmix is 1."""
    import mujoco
    from brax.io import mjcf

    if not hasattr(mujoco.MjModel, "geom_solmix"):
        validate = mjcf.validate_model
        mjcf.validate_model = lambda model: validate(_ModelWithUniformSolmix(model))


_let_brax_validate_models_of_mujoco_4_1()


@struct.dataclass
class EnvState:
    """State of one environment (a leading [N] axis once vmapped)."""

    core: Any
    """The brax `State` of the current step (pipeline state, obs, reward, done...)."""
    reset_core: Any
    """The brax `State` this environment restarts from when an episode ends."""
    steps: jax.Array
    """int32: steps taken in the current episode."""

    @property
    def obs(self) -> jax.Array:
        return self.core.obs


class StepInfo(NamedTuple):
    """What one step reports besides the new state."""

    reward: jax.Array
    """float32 []: reward of the step."""
    terminated: jax.Array
    """bool []: the episode ended by the task's own termination (no bootstrap)."""
    truncated: jax.Array
    """bool []: the episode hit the time limit without terminating (bootstrap)."""
    final_obs: jax.Array
    """float32 [obs]: the observation reached by this step, before any reset."""

    @property
    def done(self) -> jax.Array:
        """bool []: the episode ended at this step (terminated or truncated)."""
        return jnp.logical_or(self.terminated, self.truncated)


class Env:
    """One task with episode time limit and automatic reset; pure methods.

    `episode_length` None is the task's own time limit (a `MujocoTask`'s `time_limit`; 1000 for
    brax's tasks). A MuJoCo task runs on `physics` (`PHYSICS`; None: `default_physics()`), with
    `physics_threads` threads of C MuJoCo's batch; brax's tasks on brax's `backend`.
    """

    def __init__(
        self,
        task: str,
        backend: str = "mjx",
        episode_length: int | None = None,
        max_ls_iterations: int | None = None,
        physics: str | None = None,
        physics_threads: int | None = None,
    ):
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend {backend!r}; valid backends: {', '.join(BACKENDS)}")
        if physics is not None and physics not in PHYSICS:
            raise ConfigError(f"unknown physics {physics!r}; valid: {', '.join(PHYSICS)}")
        self.task = canonical_task(task)
        self.backend = task_backend(self.task, backend)
        mujoco_warnings.route_to_python()  # before any model loads: no MUJOCO_LOG.TXT in the user's folder
        self._env = make_task(self.task, self.backend)
        self.physics = self._physics_of(physics)
        """`mujoco` or `mjx` for a MuJoCo task; for any other, brax's pipeline (`brax/mjx`, ...)."""
        self.episode_length = getattr(self._env, "time_limit", 1000) if episode_length is None else episode_length
        if (
            max_ls_iterations is not None
            and self.backend == "mjx"
            and self._env.sys.opt.ls_iterations > max_ls_iterations
        ):
            self._env.sys = self.physics_model(max_ls_iterations)
        self._stepper = self._env
        self.physics_threads = None
        """Threads of C MuJoCo's batch per call (None on any other physics)."""
        if self.physics == "mujoco":
            from pi_jax.tasks.c_physics import CPhysics

            self._stepper = CPhysics(self._env, physics_threads)
            self.physics_threads = self._stepper.threads
        # One trace of the reset, shared by `reset`, `resample_reset` and `observation_size`
        # (tracing an MJX reset takes seconds; jit's cache makes the later uses free).
        self._brax_reset = jax.jit(lambda key: self._stepper.reset(key))

    def _physics_of(self, physics: str | None) -> str:
        if not isinstance(self._env, MujocoTask):
            if physics is not None:
                raise ConfigError(
                    f"physics {physics!r} is for MuJoCo tasks (pi_jax.tasks.MujocoTask); {self.task} runs on "
                    f"brax's {self.backend} pipeline"
                )
            return f"brax/{self.backend}"
        return default_physics() if physics is None else physics

    @classmethod
    def from_config(cls, config) -> Env:
        """The environment a `Config` trains on (task, backend, physics, time limit, solver setting)."""
        return cls(
            config.env,
            config.backend,
            config.episode_length,
            config.max_ls_iterations,
            config.physics,
            config.physics_threads,
        )

    @property
    def brax_env(self):
        """The wrapped brax `PipelineEnv` (for physics checks and rendering)."""
        return self._env

    def physics_model(self, ls_iterations: int):
        """This task's MJX model with `opt.ls_iterations` set (see `pi_jax.physics_check`)."""
        return self._env.sys.tree_replace({"opt.ls_iterations": ls_iterations})

    @functools.cached_property
    def observation_size(self) -> int:
        """Length of an observation, read from the shapes of a traced reset.

        brax's own `observation_size` runs a whole reset eagerly, op by op, which
        costs seconds and leaks memory on every call (checkpoints record this size).
        """
        reset = jax.eval_shape(self._brax_reset, jax.random.PRNGKey(0))
        return int(reset.obs.shape[-1])

    @property
    def action_size(self) -> int:
        return int(self._env.action_size)

    @property
    def action_low(self) -> float | np.ndarray:
        """Lower end of the action range: a MuJoCo task's actuator ctrlrange (Gymnasium's action
        space; Humanoid-v5's is +-0.4), -1 for brax's tasks."""
        return self._action_range[0]

    @property
    def action_high(self) -> float | np.ndarray:
        return self._action_range[1]

    @functools.cached_property
    def _action_range(self):
        """A MuJoCo task's actuators without a ctrlrange (`ctrllimited` false) are not clipped."""
        if isinstance(self._env, MujocoTask):
            model = self._env.sys.mj_model
            limited = np.asarray(model.actuator_ctrllimited, bool)
            ctrlrange = np.asarray(model.actuator_ctrlrange, np.float32)
            return np.where(limited, ctrlrange[:, 0], -np.inf), np.where(limited, ctrlrange[:, 1], np.inf)
        return -1.0, 1.0

    def reset(self, key: jax.Array) -> EnvState:
        core = self._brax_reset(key)
        return EnvState(core=core, reset_core=core, steps=jnp.zeros((), jnp.int32))

    def resample_reset(self, state: EnvState, key: jax.Array) -> EnvState:
        """Draws a new random state to restart from at the next episode end."""
        return state.replace(reset_core=self._brax_reset(key))

    def step(self, state: EnvState, action: jax.Array) -> tuple[EnvState, StepInfo]:
        """Steps one environment with `action` in [-1, 1]^action_size, resetting it if done."""
        core = self._stepper.step(state.core, action)
        steps = state.steps + 1
        terminated = jnp.asarray(core.done) > 0.5
        truncated = jnp.logical_and(steps >= self.episode_length, jnp.logical_not(terminated))
        done = jnp.logical_or(terminated, truncated)
        info = StepInfo(
            reward=jnp.asarray(core.reward, jnp.float32),
            terminated=terminated,
            truncated=truncated,
            final_obs=core.obs,
        )
        next_core = jax.tree.map(lambda r, c: jnp.where(done, r, c), state.reset_core, core)
        next_state = EnvState(
            core=next_core,
            reset_core=state.reset_core,
            steps=jnp.where(done, jnp.zeros_like(steps), steps),
        )
        return next_state, info
