"""Do MJX and C MuJoCo integrate RK4 alike? One substep from the states Gymnasium visits, three ways.

For each task that Gymnasium integrates with RK4, from 100 states `gymnasium.make(task)` visits
under random actions (the solver's warm start and ctrl included), one substep is taken by:
  C:        `mj_step` (MuJoCo 4.2.0, float64);
  MJX:      `mjx.step` in float64 (jax_enable_x64), with C's capsule-plane contact frames
            (`pi_jax.tasks.c_contact_frames`), as pi_jax's MJX tasks step;
  textbook: RK4 built in Python from C's own `mj_forward` (each stage warm started as the step
            starts, as C's stages are) and `mj_integratePos`: stage i at q0 '+' h sum_j A_ij v_j,
            the step at q0 '+' h sum_j B_j v_j, on the tableau A = diag(1/2, 1/2, 1),
            B = 1/6, 1/3, 1/3, 1/6.
Every side runs the Newton solver (MJX has no PGS, humanoid.xml's), with MuJoCo's 50 line-search
iterations. Printed per task: the largest |difference| in qvel and qpos of each pair.
  python docs/results/rk4-2026-12-24/rk4.py > docs/results/rk4-2026-12-24/rk4.log
"""

import gymnasium
import jax
import mujoco
import numpy as np

jax.config.update("jax_enable_x64", True)

from mujoco import mjx  # noqa: E402

from pi_jax.tasks.c_contact_frames import c_contact_frames  # noqa: E402

A = [[0.5], [0.0, 0.5], [0.0, 0.0, 1.0]]
B = [1 / 6, 1 / 3, 1 / 3, 1 / 6]
TASKS = ("Hopper-v5", "Walker2d-v5", "Ant-v5", "Humanoid-v5", "Reacher-v5", "Swimmer-v5")


def accelerations(model, data, qpos, qvel, warmstart):
    data.qpos[:], data.qvel[:], data.qacc_warmstart[:] = qpos, qvel, warmstart
    mujoco.mj_forward(model, data)
    return data.qacc.copy()


def moved(model, qpos, qvel, h):
    qpos = qpos.copy()
    mujoco.mj_integratePos(model, qpos, qvel, h)
    return qpos


def textbook_rk4(model, data, qpos0, qvel0, warmstart):
    h = model.opt.timestep
    velocities, accels = [qvel0], [accelerations(model, data, qpos0, qvel0, warmstart)]
    for row in A:
        dv = sum(a * v for a, v in zip(row, velocities))
        velocities.append(qvel0 + h * sum(a * acc for a, acc in zip(row, accels)))
        accels.append(accelerations(model, data, moved(model, qpos0, dv, h), velocities[-1], warmstart))
    qvel = qvel0 + h * sum(b * acc for b, acc in zip(B, accels))
    return moved(model, qpos0, sum(b * v for b, v in zip(B, velocities)), h), qvel


def compare(task: str, states: int = 100) -> dict[str, tuple[float, float]]:
    env = gymnasium.make(task)
    env.action_space.seed(0)
    model, data = env.unwrapped.model, env.unwrapped.data
    model.opt.solver = mujoco.mjtSolver.mjSOL_NEWTON  # this process's copy: MJX has no PGS
    mjx_model = mjx.put_model(model)

    @jax.jit
    def mjx_step(qpos, qvel, warmstart, ctrl):
        with c_contact_frames():
            start = mjx.make_data(mjx_model).replace(qpos=qpos, qvel=qvel, qacc_warmstart=warmstart, ctrl=ctrl)
            return mjx.step(mjx_model, start)

    env.reset(seed=0)
    worst = {pair: np.zeros(2) for pair in ("MJX - C", "textbook - C", "MJX - textbook")}
    scratch = mujoco.MjData(model)
    for _ in range(states):
        qpos0, qvel0, warm, ctrl = data.qpos.copy(), data.qvel.copy(), data.qacc_warmstart.copy(), data.ctrl.copy()
        c = mujoco.MjData(model)
        c.qpos[:], c.qvel[:], c.qacc_warmstart[:], c.ctrl[:] = qpos0, qvel0, warm, ctrl
        mujoco.mj_step(model, c)
        scratch.ctrl[:] = ctrl
        textbook = textbook_rk4(model, scratch, qpos0, qvel0, warm)
        m = mjx_step(qpos0, qvel0, warm, ctrl)
        sides = {"MJX": (np.asarray(m.qvel), np.asarray(m.qpos)), "C": (c.qvel, c.qpos), "textbook": textbook[::-1]}
        for pair in worst:
            a, b = (sides[name] for name in pair.split(" - "))
            worst[pair] = np.maximum(worst[pair], [np.abs(a[0] - b[0]).max(), np.abs(a[1] - b[1]).max()])
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    return {pair: tuple(map(float, values)) for pair, values in worst.items()}


def main():
    pairs = ("MJX - C", "textbook - C", "MJX - textbook")
    print("| task | " + " | ".join(f"{pair}: qvel / qpos" for pair in pairs) + " |")
    print("| --- | --- | --- | --- |")
    for task in TASKS:
        worst = compare(task)
        print(f"| {task} | " + " | ".join(f"{v:.1e} / {q:.1e}" for v, q in worst.values()) + " |", flush=True)


if __name__ == "__main__":
    main()
