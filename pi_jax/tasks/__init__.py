"""The tasks: the environments a policy acts in, inside the compiled program.

- `gymnasium_v5`: the paper's seven tasks as Gymnasium v5 defines them, each a
  `mujoco_task.MujocoTask` (a Gymnasium-style MuJoCo XML with a reward in JAX), stepped by MJX
  or, through `c_physics` (an XLA FFI call over MuJoCo's batch API), by C MuJoCo;
  `gymnasium_check` measures one step of each against Gymnasium itself, and `c_contact_frames`
  is the one place where they depart from MJX to match C MuJoCo.
- `registry`: names to environments (Gymnasium's, brax's, yours: `register`).
- `envs.Env` wraps any of them with the time limit and the auto-reset; `physics_check` compares
  MJX at a solver setting with C MuJoCo.

May import: pi_jax.config, pi_jax.errors, pi_jax.console, pi_jax.native.
"""

from pi_jax.tasks.registry import register


def __getattr__(name: str):
    if name == "MujocoTask":  # imported on use: it brings in brax and MJX
        from pi_jax.tasks.mujoco_task import MujocoTask

        return MujocoTask
    raise AttributeError(f"module 'pi_jax.tasks' has no attribute {name!r}")


__all__ = ["MujocoTask", "register"]
