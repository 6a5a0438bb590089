"""What a cap on MJX's Newton iterations (`opt.iterations`) would buy on a Gymnasium task, and what
it would cost in fidelity:

    python docs/results/bench-2026-12-18-solver/solver_cap.py Ant-v5 [4 8 ...]

For the task as defined (MuJoCo's 100 iterations) and at each cap: the one-step |difference| from
Gymnasium over 300 transitions it visits (`pi_jax.tasks.gymnasium_check`, seed 0; obs and qvel, max
and median), then physics-only env steps/s of 32 envs on one device, as
`docs/results/bench-2026-12-17-gymnasium/physics_variants.py` times it. The rates are taken with
every other pi_jax process on the machine (a campaign) paused (`layout_ab.others_paused`).
"""

import importlib.util
import pathlib
import sys
import warnings

from pi_jax.tasks import gymnasium_check
from pi_jax.tasks.envs import Env

warnings.simplefilter("ignore")
RESULTS = pathlib.Path(__file__).parent.parent


def script(name: str, path: pathlib.Path):
    """A sibling measurement script, imported as a module (docs/results is no package)."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


variants = script("variants", RESULTS / "bench-2026-12-17-gymnasium/physics_variants.py")
layout_ab = script("layout_ab", RESULTS / "bench-2026-12-18-layout/layout_ab.py")


def capped_env(task: str, iterations: int | None) -> Env:
    env = Env(task, max_ls_iterations=8)
    if iterations is not None:
        env.brax_env.sys = env.brax_env.sys.tree_replace({"opt.iterations": iterations})
    return env


def main(task: str, caps: list[int]) -> None:
    transitions = gymnasium_check.visited_transitions(task, 300, seed=0)
    envs = {iterations: capped_env(task, iterations) for iterations in [None, *caps]}
    for iterations, env in envs.items():
        errors = gymnasium_check.errors(transitions, gymnasium_check.mjx_one_steps(env.brax_env, transitions))
        text = ", ".join(f"{q} {errors[q].max:.1e} / {errors[q].median:.0e}" for q in ("obs", "reward", "qvel"))
        print(f"{task}, iterations {iterations or 'as defined'}: max / median |difference|: {text}", flush=True)
    with layout_ab.others_paused():
        for iterations, env in envs.items():
            rate = variants.rate(env)
            print(f"{task}, iterations {iterations or 'as defined'}: {rate:,.0f} env steps/s", flush=True)


if __name__ == "__main__":
    main(sys.argv[1], [int(n) for n in sys.argv[2:]])
