"""What a cap on MJX's Newton iterations (`opt.iterations`) would buy on a Gymnasium task, and what
it would cost in fidelity:

    python docs/results/bench-2026-12-18-solver/solver_cap.py Ant-v5 [4 8 ...]

For the task as defined (MuJoCo's 100 iterations) and at each cap: the one-step |difference| from
Gymnasium over 300 transitions it visits (`pi_jax.tasks.gymnasium_check`, seed 0; obs and qvel, max
and median), then physics-only env steps/s of 32 envs on one device, as
`docs/results/bench-2026-12-17-gymnasium/physics_variants.py` times it. The rates are taken with
every other pi_jax process on the machine (a campaign) paused by SIGSTOP and continued after.
"""

import importlib.util
import os
import pathlib
import signal
import subprocess
import sys
import warnings

from pi_jax.tasks import gymnasium_check
from pi_jax.tasks.envs import Env

warnings.simplefilter("ignore")
VARIANTS_SCRIPT = pathlib.Path(__file__).parent.parent / "bench-2026-12-17-gymnasium/physics_variants.py"
_spec = importlib.util.spec_from_file_location("variants", VARIANTS_SCRIPT)
variants = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(variants)


def capped_env(task: str, iterations: int | None) -> Env:
    env = Env(task, max_ls_iterations=8)
    if iterations is not None:
        env.brax_env.sys = env.brax_env.sys.tree_replace({"opt.iterations": iterations})
    return env


def main(task: str, caps: list[int]) -> None:
    transitions = gymnasium_check.visited_transitions(task, 300, seed=0)
    settings = [None, *caps]
    for iterations in settings:
        env = capped_env(task, iterations)
        errors = gymnasium_check.errors(transitions, gymnasium_check.mjx_one_steps(env.brax_env, transitions))
        text = ", ".join(f"{q} {errors[q].max:.1e} / {errors[q].median:.0e}" for q in ("obs", "reward", "qvel"))
        print(f"{task}, iterations {iterations or 'as defined'}: max / median |difference|: {text}", flush=True)
    listed = subprocess.run(["pgrep", "-f", "pi_jax|submitit"], capture_output=True, text=True).stdout
    paused = [int(pid) for pid in listed.split() if int(pid) != os.getpid()]
    print(f"pausing {len(paused)} processes", flush=True)
    for pid in paused:
        os.kill(pid, signal.SIGSTOP)
    try:
        for iterations in settings:
            rate = variants.rate(capped_env(task, iterations))
            print(f"{task}, iterations {iterations or 'as defined'}: {rate:,.0f} env steps/s", flush=True)
    finally:
        for pid in paused:
            os.kill(pid, signal.SIGCONT)
        print("continued", flush=True)


if __name__ == "__main__":
    main(sys.argv[1], [int(n) for n in sys.argv[2:]])
