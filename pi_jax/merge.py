"""Join runs of other seeds: `python -m pi_jax.merge PART_DIR [PART_DIR ...] --out RUN_DIR`.

A 5-seed cell too long for one sitting trains as parts, each its own run directory:

    python train.py --env Ant-v5 --policy pi --seeds 2 --run-dir runs/ant-pi-1-2
    python train.py --env Ant-v5 --policy pi --seeds 2 --first-seed 3 --run-dir runs/ant-pi-3-4
    python train.py --env Ant-v5 --policy pi --seeds 1 --first-seed 5 --run-dir runs/ant-pi-5
    python -m pi_jax.merge runs/ant-pi-1-2 runs/ant-pi-3-4 runs/ant-pi-5 --out runs/ant-pi

RUN_DIR is then the run directory of seeds 1-5 that `pi_jax.report` and `pi_jax.evaluate` read
(pi_jax.run.merge says what it holds). The parts must be completed runs of one config, their seeds
together a whole range; each evaluated the same way, or none of them.
"""

from __future__ import annotations

import argparse
import sys

import pi_jax
from pi_jax.errors import UserError, exit_with_error


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m pi_jax.merge",
        description="Join completed runs of one config that trained other seeds into one run directory.",
    )
    parser.add_argument("parts", nargs="+", metavar="PART_DIR", help="the run directories to join")
    parser.add_argument("--out", required=True, metavar="RUN_DIR", help="the run directory to write (must not exist)")
    return parser


def main(argv: list[str] | None = None) -> int:
    pi_jax.setup()  # before jax starts: XLA's CPU flags, MuJoCo's GL backend, the stderr filter
    parser = build_parser()
    args = parser.parse_args(argv)
    from pi_jax.run.merge import merge_runs

    try:
        summary = merge_runs(args.parts, args.out)
    except UserError as error:
        exit_with_error(parser, error)
    seeds = summary["seeds"]
    print(
        f"{args.out}: {summary['env']} / {summary['policy']}, seeds {seeds[0]}-{seeds[-1]} from "
        f"{len(summary['parts'])} run(s); final reward {summary['mean']['final_reward']:.1f} over seeds"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
