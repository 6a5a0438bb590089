"""Physics-only env steps/s of the seven Gymnasium tasks, C MuJoCo and MJX, on the installed stack.

    python physics.py [--tasks Hopper-v5 ...] [--out physics-<mujoco version>.json]

One env step is the task's frame skip of `mj_step`, 160 environments, random actions in the
actuators' range. C MuJoCo: `mujoco.batch.Batch(model, nsim=160, nthread=2)`, one `step` call
per env step. MJX: pi_jax's own environment layer (`pi_jax.tasks.envs.Env`, the paper preset's
8 line-search iterations) as `pi_jax.bench.physics_throughput` runs it, 160 envs in one vmapped
batch on one device. Each figure is the fastest of three timed calls. Run once per stack, on idle
cores, to choose the MuJoCo / MJX pair (issue 55).
"""

import argparse
import json
import time

import gymnasium
import mujoco.batch
import numpy as np

from pi_jax import bench
from pi_jax.config import Config
from pi_jax.run import versions
from pi_jax.tasks.envs import Env
from pi_jax.tasks.gymnasium_v5 import TASKS

ENVS, C_STEPS, MJX_STEPS = 160, 200, 64


def c_throughput(name: str) -> float:
    gym_env = gymnasium.make(name).unwrapped  # Gymnasium's own model (humanoid.xml: PGS) and frame skip
    model = gym_env.model
    batch = mujoco.batch.Batch(model, nsim=ENVS, nthread=2)
    batch.reset()
    low, high = model.actuator_ctrlrange.T  # [nu] each
    actions = np.random.default_rng(0).uniform(low, high, (C_STEPS, ENVS, model.nu))
    best = float("inf")
    for _ in range(3):
        batch.reset()
        start = time.perf_counter()
        for action in actions:
            batch.ctrl = action
            batch.step(nstep=gym_env.frame_skip)
        best = min(best, time.perf_counter() - start)
    return ENVS * C_STEPS / best


def mjx_throughput(name: str) -> float:
    env = Env.from_config(Config(env=name))
    return bench.physics_throughput(env, groups=1, group_size=ENVS, steps=MJX_STEPS)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    parser.add_argument("--out")
    args = parser.parse_args()
    stack = versions.installed()
    rows = {}
    for name in args.tasks:
        rows[name] = {"c": c_throughput(name), "mjx": mjx_throughput(name)}
        print(f"{name}: C {rows[name]['c']:,.0f}  MJX {rows[name]['mjx']:,.0f} env steps/s", flush=True)
    out = args.out or f"physics-mujoco{stack['mujoco']}.json"
    with open(out, "w") as f:
        json.dump({"versions": stack, "envs": ENVS, "env_steps_per_second": rows}, f, indent=1)


if __name__ == "__main__":
    main()
