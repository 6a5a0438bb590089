"""`python train.py`: the command line over `pi_jax.experiment.train`; no training logic."""

from __future__ import annotations

import argparse
import datetime
import os
import pathlib
import sys

from pi_jax import config as config_lib
from pi_jax.config import ConfigError

DEFAULT_PRESET = "paper"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="train.py",
        description="Train a policy with PPO on a brax/MJX task, all seeds in one XLA program.",
    )
    parser.add_argument("--env", help=f"task: {', '.join(config_lib.TASKS)} (default: from the config)")
    parser.add_argument("--policy", help=f"policy: {', '.join(config_lib.POLICIES)} (default: from the config)")
    parser.add_argument("--seeds", type=int, help="train seeds 1..N together (default: from the config)")
    parser.add_argument("--steps", type=int, help="env steps per seed (default: from the config)")
    parser.add_argument(
        "--config", default=DEFAULT_PRESET,
        help="a YAML file, or the name of a preset in configs/ (default: paper)",
    )
    parser.add_argument("--run-dir", help="where to write the run (default: runs/<env>-<policy>-<time>/)")
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help="override one config key (repeatable), e.g. --set num_envs=64",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def resolve_config(args: argparse.Namespace) -> config_lib.Config:
    """The preset, then the flags, then --set overrides; validated once."""
    values = {}
    for flag, key in (("env", "env"), ("policy", "policy"), ("seeds", "seeds"), ("steps", "total_steps")):
        if getattr(args, flag) is not None:
            values[key] = getattr(args, flag)
    for text in args.overrides:
        key, value = config_lib.parse_override(text)
        values[key] = value
    return config_lib.from_dict(values, base=config_lib.load(args.config))


def check_run_dir(run_dir: pathlib.Path) -> None:
    if run_dir.exists() and (not run_dir.is_dir() or any(run_dir.iterdir())):
        raise ConfigError(f"run directory {str(run_dir)!r} already exists and is not empty; choose another --run-dir")


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        config = resolve_config(args)
        if args.run_dir:
            run_dir = pathlib.Path(args.run_dir)
        else:
            stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
            run_dir = pathlib.Path("runs") / f"{config.env}-{config.policy}-{stamp}"
        check_run_dir(run_dir)
    except ConfigError as error:
        parser.exit(2, f"train.py: error: {error}\n")

    # Reuse compiled programs across runs of the same config (jax's persistent cache).
    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(pathlib.Path.home() / ".cache" / "pi_jax" / "xla"))
    from pi_jax.experiment import train  # imports jax: only once the input is known good

    train(config, run_dir, progress=not args.no_progress)
    return 0


if __name__ == "__main__":
    sys.exit(main())
