"""MJX at a solver setting against C MuJoCo on the same model (pi_jax.tasks.physics_check).

    python -m pi_jax.physics_check [--env hopper] [--ls-iterations 50,8] [--steps 200]

For each `ls_iterations` setting: the largest one-step error in qpos and qvel against C MuJoCo
(float64) from every state of a random-action rollout, the open-loop drift, and the one-step
difference from the first setting (give MuJoCo's default, 50, first).
"""

from __future__ import annotations

import argparse
import json
import sys

import pi_jax


def main(argv: list[str] | None = None) -> int:
    pi_jax.setup()  # before jax starts: XLA's CPU flags, MuJoCo's GL backend, the stderr filter
    parser = argparse.ArgumentParser(prog="python -m pi_jax.physics_check", description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="hopper")
    parser.add_argument("--ls-iterations", default="50,8", help="comma-separated settings; the first is the reference")
    parser.add_argument("--steps", type=int, default=200, help="env steps of the C MuJoCo rollout")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", help="also write the results as JSON here")
    args = parser.parse_args(argv)

    from pi_jax.config import GENERALIZED_ONLY, TASKS, canonical_task
    from pi_jax.errors import exit_with_error

    args.env = canonical_task(args.env)

    try:
        settings = [int(s) for s in args.ls_iterations.split(",") if s.strip()]
    except ValueError:
        exit_with_error(parser, f"--ls-iterations must be integers, got {args.ls_iterations!r}")
    if args.env not in TASKS or args.env in GENERALIZED_ONLY:
        exit_with_error(parser, f"--env must be an MJX task, got {args.env!r}")
    if not settings or min(settings) < 1 or args.steps < 1:
        exit_with_error(parser, "--ls-iterations and --steps must be at least 1")

    from pi_jax.tasks.physics_check import compare  # imports jax and mujoco: after the checks

    results = compare(args.env, settings, args.steps, args.seed)
    print(f"{args.env}, {args.steps} env steps of random actions, MJX (float32) vs C MuJoCo (float64)")
    print(
        f"{'ls_iterations':>13}  {'one-step qpos':>13}  {'one-step qvel':>13}  {'drift qpos':>10}  "
        f"{'one-step qvel vs ' + str(settings[0]):>20}"
    )
    for r in results:
        print(
            f"{r.ls_iterations:>13}  {r.one_step_qpos:>13.2e}  {r.one_step_qvel:>13.2e}  {r.drift_qpos:>10.2e}  "
            f"{r.one_step_qvel_vs_first:>20.2e}"
        )
    if args.out:
        with open(args.out, "w") as f:
            json.dump(
                {"env": args.env, "steps": args.steps, "seed": args.seed, "results": [r._asdict() for r in results]},
                f,
                indent=2,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
