"""What calling C MuJoCo from inside the program costs beside the physics: XLA FFI against
jax.pure_callback, per env step of a batch, on Hopper-v5 (one device, one thread).

  ffi:            pi_jax's call (tasks/csrc/mujoco_batch.cc): state rows in and out, the
                  fields out, mj_step x frame skip per environment;
  pure_callback:  the same step in Python through mujoco.batch.Batch (state rows copied in and
                  out, ctrl written, step, qpos/qvel copied out), called by jax.pure_callback;
  callback alone: jax.pure_callback of a function that only returns zeros of the same shapes
                  (what the callback mechanism costs with no physics at all).
Each is timed inside one jitted lax.scan of 256 env steps, the fastest of 3 calls after 2.
  python docs/results/bench-2026-12-24-c-physics/call_cost.py
"""

import time

import jax
import jax.numpy as jnp
import mujoco
import mujoco.batch
import numpy as np

from pi_jax.tasks.envs import Env

STEPS = 256


def timed(fn, *args):
    for _ in range(2):
        jax.block_until_ready(fn(*args))
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - start)
    return best


def measure(env: Env, n: int) -> None:
    """Prints the three ways' cost for a batch of n environments."""
    stepper, task = env._stepper, env.brax_env
    nq, nv, nu = task.mj_model.nq, task.mj_model.nv, task.mj_model.nu
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), n))
    rows = state.core.pipeline_state.rows
    actions = jnp.zeros((STEPS, n, nu))
    batch = mujoco.batch.Batch(task.mj_model, n, nthread=1)

    def python_step(rows, action):
        batch.state[:] = np.asarray(rows).view(np.float64)
        batch.ctrl = action
        batch.step(nstep=task._n_frames)
        return batch.state.view(np.uint32).copy(), batch.qpos.astype(np.float32), batch.qvel.astype(np.float32)

    shapes = (
        jax.ShapeDtypeStruct(rows.shape, jnp.uint32),
        jax.ShapeDtypeStruct((n, nq), jnp.float32),
        jax.ShapeDtypeStruct((n, nv), jnp.float32),
    )
    zeros = lambda rows, action: tuple(np.zeros(s.shape, s.dtype) for s in shapes)  # noqa: E731

    def scan(step):
        return jax.jit(lambda rows, actions: jax.lax.scan(lambda r, a: (step(r, a), None), rows, actions)[0])

    ffi = scan(lambda r, a: stepper._call("pi_jax_mujoco_step", r, a).rows)
    callback = scan(lambda r, a: jax.pure_callback(python_step, shapes, r, a)[0])
    empty = scan(lambda r, a: jax.pure_callback(zeros, shapes, r, a)[0])
    for name, fn in (("ffi", ffi), ("pure_callback", callback), ("callback alone", empty)):
        seconds = timed(fn, rows, actions)
        print(
            f"{n:4d} envs, {name:15s}: {1e6 * seconds / STEPS:8.1f} us per env step of the batch, "
            f"{n * STEPS / seconds:10,.0f} env steps/s",
            flush=True,
        )


def main():
    env = Env("Hopper-v5", physics="mujoco", physics_threads=1)
    for n in (1, 32, 160):
        measure(env, n)


if __name__ == "__main__":
    main()
