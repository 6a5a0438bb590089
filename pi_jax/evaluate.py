"""Evaluate saved policies: `python -m pi_jax.evaluate RUN_DIR [--episodes N] [--branch B] ...`.

Runs N full episodes per seed inside one compiled program (seeds and episodes
vmapped), prints the mean and std of the return per seed and over seeds, and
writes them to RUN_DIR/eval.json. `--branch all` on a `pi` run also evaluates
each branch of the trained policy alone (the paper's ablation); the branch is a
traced input, so every branch reuses the same compiled program. `--gymnasium` also runs
the policies in Gymnasium itself (C MuJoCo) and prints what they keep of their return in the program
(on the run's own physics, which the report names).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import pi_jax
from pi_jax.config import BRANCH_CHOICES
from pi_jax.errors import UserError, exit_with_error

PHYSICS_NAMES = {"mujoco": "C MuJoCo", "mjx": "MJX"}


def physics_name(physics: str) -> str:
    """How the report names a run's physics (eval.json's "physics"): "C MuJoCo", "MJX", or brax's
    pipeline ("brax/generalized")."""
    return PHYSICS_NAMES.get(physics, physics)


def format_report(report: dict[str, Any]) -> str:
    mode = "deterministic" if report["deterministic"] else "stochastic"
    physics = physics_name(report["physics"])
    lines = [
        f"{report['env']} / {report['policy']} on {physics}, checkpoint at update {report['checkpoint_update']}, "
        f"{report['episodes_per_seed']} {mode} episodes per seed"
    ]
    for name, result in report["branches"].items():
        per_seed = ", ".join(f"seed {s}: {r['mean']:.1f} +- {r['std']:.1f}" for s, r in result["per_seed"].items())
        lines.append(f"  {name:>9}: {result['mean']:.1f} +- {result['std']:.1f} over seeds ({per_seed})")
    if "gymnasium" in report:
        gym, program = report["gymnasium"], report["branches"].get("all", {"mean": 0.0})
        per_seed = ", ".join(f"seed {s}: {r['mean']:.1f}" for s, r in gym["per_seed"].items())
        kept = (
            f"{gym['mean'] / program['mean']:.0%} of the return in the program ({physics})"
            if program["mean"] > 0
            else f"the return in the program ({physics}) is not positive"
        )
        lines.append(
            f"  in Gymnasium {gym['task']} (C MuJoCo), from {gym.get('starts', 'its own resets')}: "
            f"{gym['mean']:.1f} +- {gym['std']:.1f} over seeds "
            f"({per_seed}); {kept}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    pi_jax.setup()  # before jax starts: XLA's CPU flags, MuJoCo's GL backend, the stderr filter
    parser = argparse.ArgumentParser(prog="python -m pi_jax.evaluate", description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", help="a run directory, or one checkpoint step folder in it")
    parser.add_argument("--episodes", type=int, default=10, help="episodes per seed (default 10)")
    parser.add_argument(
        "--branch",
        default="all",
        choices=BRANCH_CHOICES,
        help="policy branch; 'all' on a pi run also reports each branch alone",
    )
    parser.add_argument("--seed", type=int, help="evaluate only this seed")
    parser.add_argument("--step", type=int, help="checkpoint update to load (default: latest)")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        "--deterministic",
        dest="deterministic",
        action="store_true",
        default=True,
        help="act with the Gaussian mean (default)",
    )
    mode.add_argument("--stochastic", dest="deterministic", action="store_false", help="sample actions")
    parser.add_argument(
        "--gymnasium",
        action="store_true",
        help="also run the (deterministic) policies in Gymnasium itself, C MuJoCo, and compare",
    )
    args = parser.parse_args(argv)
    if args.episodes < 1:
        exit_with_error(parser, f"--episodes must be at least 1, got {args.episodes}")
    from pi_jax.evaluation.episodes import evaluate  # imports jax: after the arguments are checked

    try:
        report = evaluate(args.run_dir, args.episodes, args.branch, args.seed, args.deterministic, args.step)
        if args.gymnasium:
            from pi_jax.evaluation.gymnasium_transfer import evaluate_in_gymnasium

            report["gymnasium"] = evaluate_in_gymnasium(args.run_dir, args.episodes, report["seeds"], args.step)
    except UserError as error:
        exit_with_error(parser, error)
    from pi_jax.evaluation.policy import locate
    from pi_jax.run.directory import write_atomic

    run_dir, _ = locate(args.run_dir, None)
    write_atomic(run_dir / "eval.json", json.dumps(report, indent=2) + "\n")
    print(format_report(report))
    print(f"written to {run_dir / 'eval.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
