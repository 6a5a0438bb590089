"""Where an MJX task's physics time goes: env steps/s of one task as defined and with one model
option changed (integrator, contacts, solver iterations). One device, 32 envs, 16 steps per
call, the fastest of three calls after two untimed ones (as pi_jax.bench times).

    python docs/results/bench-2026-12-17-gymnasium/physics_variants.py Hopper-v5
"""

import sys
import time
import warnings

import jax
import mujoco

from pi_jax.tasks.envs import Env

warnings.simplefilter("ignore")
ENVS, STEPS = 32, 16


def rate(env: Env) -> float:
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), ENVS))

    def roll(state, key):
        def step(state, key):
            action = jax.random.uniform(key, (ENVS, env.action_size), minval=-1, maxval=1)
            return jax.vmap(env.step)(state, action)[0], None

        return jax.lax.scan(step, state, jax.random.split(key, STEPS))[0]

    roll = jax.jit(roll)
    for i in range(2):
        state = jax.block_until_ready(roll(state, jax.random.PRNGKey(i)))
    best = float("inf")
    for i in range(3):
        start = time.perf_counter()
        state = jax.block_until_ready(roll(state, jax.random.PRNGKey(10 + i)))
        best = min(best, time.perf_counter() - start)
    return ENVS * STEPS / best


VARIANTS = {
    "as defined": {},
    "Euler instead of RK4": {"opt.integrator": int(mujoco.mjtIntegrator.mjINT_EULER)},
    "contacts off": {"opt.disableflags": int(mujoco.mjtDisableBit.mjDSBL_CONTACT)},
    "at most 1 solver iteration": {"opt.iterations": 1},
    "at most 4 solver iterations": {"opt.iterations": 4},
}

if __name__ == "__main__":
    for name, change in VARIANTS.items():
        env = Env(sys.argv[1], max_ls_iterations=8)
        if change:
            env.brax_env.sys = env.brax_env.sys.tree_replace(change)
        print(f"{sys.argv[1]}, {name}: {rate(env):,.0f} env steps/s", flush=True)
