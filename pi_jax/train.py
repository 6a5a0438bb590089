"""`python train.py`: the command line over `pi_jax.run.experiment.train`; no training logic.

By default the training runs in a child process that this one watches (pi_jax.run.supervisor):
one that stalls is killed and the run continued from its last checkpoint. `train_watched` is
the same from Python (a notebook).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import pathlib
import sys

import yaml

import pi_jax
from pi_jax import config as config_lib
from pi_jax.config import ConfigError, first_conflict, step_count
from pi_jax.errors import UserError, exit_with_error
from pi_jax.run.directory import default_run_dir, load_run_config, refuse_if_trained_elsewhere
from pi_jax.run.supervisor import (
    MAX_STALLS,
    STALL_MINUTES,
    Commands,
    RunStalled,
    check_limits,
    stop_with_watcher,
    supervise,
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="train.py",
        description="Train a policy with PPO or ACKTR on a brax/MJX task, all seeds in one XLA program.",
    )
    parser.add_argument("--env", help=f"task: {', '.join(config_lib.TASKS)} (default: from the config)")
    parser.add_argument("--policy", help=f"policy: {', '.join(config_lib.POLICIES)} (default: from the config)")
    parser.add_argument(
        "--algo",
        help=f"learner: {', '.join(config_lib.ALGORITHMS)} (default: from the config; without --config, "
        "--algo acktr starts from configs/acktr.yaml)",
    )
    parser.add_argument("--seeds", type=int, help="train N seeds together (default: from the config)")
    parser.add_argument(
        "--first-seed",
        type=int,
        metavar="S",
        help="the first seed's number: --first-seed 3 --seeds 2 trains seeds 3 and 4, as a 5-seed run "
        "would (default 1; python -m pi_jax.merge joins such runs)",
    )
    parser.add_argument(
        "--steps",
        metavar="N",
        help="env steps per seed: 2000000, 2_000_000 or 2e6 (default: from the config)",
    )
    parser.add_argument(
        "--config",
        help="a YAML file, or the name of a preset in configs/ (default: paper)",
    )
    parser.add_argument(
        "--resume",
        metavar="RUN_DIR",
        help="continue RUN_DIR from its latest checkpoint (its saved config; --steps may extend it)",
    )
    parser.add_argument(
        "--from-update",
        type=int,
        metavar="N",
        help="with --resume: continue from the checkpoint of update N instead of the latest "
        "(metrics after N are dropped, newer checkpoints moved to RUN_DIR/discarded_checkpoints/)",
    )
    parser.add_argument("--run-dir", help="where to write the run (default: runs/<env>-<policy>-<time>/)")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one config key (repeatable), e.g. --set num_envs=64",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--stall-min",
        type=float,
        default=STALL_MINUTES,
        metavar="MIN",
        help="a chunk that writes no metrics for MIN minutes (or 20 times the median time between chunks, "
        f"if longer) has stalled: the training process is killed and the run continued from its last "
        f"checkpoint (default: {STALL_MINUTES:g}; 0: train in this process, unwatched)",
    )
    parser.add_argument(
        "--max-stalls",
        type=int,
        default=MAX_STALLS,
        metavar="N",
        help=f"stalls continued before the run fails (default: {MAX_STALLS})",
    )
    return parser


def requested_values(args: argparse.Namespace) -> dict:
    """The config keys set on the command line by flags, then by --set."""
    values = {}
    for flag, key in (
        ("env", "env"),
        ("policy", "policy"),
        ("algo", "algorithm"),
        ("seeds", "seeds"),
        ("first_seed", "first_seed"),
    ):
        if getattr(args, flag) is not None:
            values[key] = getattr(args, flag)
    if args.steps is not None:
        values["total_steps"] = step_count(args.steps)
    for text in args.overrides:
        key, value = config_lib.parse_override(text)
        values[key] = value
    return values


def config_from_args(args: argparse.Namespace) -> config_lib.Config:
    """The preset, then the flags, then --set overrides; validated once."""
    preset = args.config or config_lib.ALGORITHM_PRESETS.get(args.algo, config_lib.ALGORITHM_PRESETS["ppo"])
    return config_lib.from_dict(requested_values(args), base=config_lib.load(preset))


def resume_config(args: argparse.Namespace, run_dir: pathlib.Path) -> config_lib.Config:
    """The saved config of `run_dir`, with the allowed changes; refuses contradictions."""
    saved = load_run_config(run_dir)
    requested = requested_values(args)
    if args.config:
        requested = {**config_lib.load(args.config).to_dict(), **requested}
    checked = config_lib.from_dict(requested, base=saved)  # validates and converts types
    key = first_conflict(checked, saved, requested)
    if key:
        raise ConfigError(
            f"cannot resume {str(run_dir)!r} with {key}={getattr(checked, key)!r}: "
            f"the run was trained with {key}={getattr(saved, key)!r}"
        )
    return checked


def check_resumable(run_dir: pathlib.Path, config: config_lib.Config, from_update: int | None) -> None:
    """The checkpoint to continue from (`from_update`, or the latest) reads back whole and
    was written by the same config. A damaged one names the newest readable one before it."""
    from pi_jax.run import checkpoints

    manager = checkpoints.open_existing(run_dir)
    try:
        step = checkpoints.step_to_restore(manager, from_update)
        try:
            meta = checkpoints.check_readable(manager, step)
        except checkpoints.CheckpointError as error:
            older = checkpoints.newest_readable(manager, before=step)
            hint = (
                "and no older checkpoint can be read"
                if older is None
                else f"the newest readable checkpoint is update {older}: "
                f"continue from it with --resume {run_dir} --from-update {older}"
            )
            raise ConfigError(f"{error}; {hint}") from None
        meta_config = config_lib.from_saved(meta["config"])
    finally:
        manager.close()
    key = first_conflict(meta_config, config, config_lib.FIELDS)
    if key:
        raise ConfigError(
            f"checkpoint {step} of {str(run_dir)!r} was written with {key}={getattr(meta_config, key)!r}, "
            f"but config.yaml says {getattr(config, key)!r}"
        )


def check_run_dir(run_dir: pathlib.Path) -> None:
    if run_dir.exists() and (not run_dir.is_dir() or any(run_dir.iterdir())):
        raise ConfigError(f"run directory {str(run_dir)!r} already exists and is not empty; choose another --run-dir")


def choose_run(args: argparse.Namespace) -> tuple[config_lib.Config, pathlib.Path]:
    """The validated config and run directory of this command; ConfigError if unusable."""
    if args.from_update is not None and not args.resume:
        raise ConfigError("--from-update N needs --resume RUN_DIR")
    if args.resume:
        if args.run_dir:
            raise ConfigError("--resume continues RUN_DIR in place; do not give --run-dir as well")
        run_dir = pathlib.Path(args.resume)
        config = resume_config(args, run_dir)
        refuse_if_trained_elsewhere(run_dir)  # here, not only in the training process: one line, status 2
        check_resumable(run_dir, config, args.from_update)
        return config, run_dir
    config = config_from_args(args)
    if args.run_dir:
        run_dir = pathlib.Path(args.run_dir)
    else:
        run_dir = default_run_dir(config, datetime.datetime.now().strftime("%Y%m%d-%H%M%S"))
    check_run_dir(run_dir)
    return config, run_dir


def training_commands(args: argparse.Namespace, run_dir: pathlib.Path) -> Commands:
    """The unwatched `train.py` commands of this run (`--stall-min 0`), as the watcher runs them:
    the one asked for (a new run in `run_dir`, or the resume), and the resume that continues it."""
    given = []
    for flag in ("env", "policy", "algo", "seeds", "first_seed", "steps", "config"):
        if getattr(args, flag) is not None:
            given += [f"--{flag.replace('_', '-')}", str(getattr(args, flag))]
    for text in args.overrides:
        given += ["--set", text]
    if args.no_progress:
        given.append("--no-progress")
    train = [sys.executable, "-m", "pi_jax.train", *given, "--stall-min", "0"]
    again = [*train, "--resume", str(run_dir)]
    if not args.resume:
        return Commands(first=[*train, "--run-dir", str(run_dir)], again=again, fresh=True)
    from_update = [] if args.from_update is None else ["--from-update", str(args.from_update)]
    return Commands(first=[*again, *from_update], again=again, fresh=False)


def train_watched(
    config: config_lib.Config,
    run_dir: str | pathlib.Path,
    *,
    progress: bool = True,
    stall_minutes: float = STALL_MINUTES,
) -> dict:
    """Trains `config` into the new `run_dir` as `python train.py` does, watched for stalls, and
    returns its summary.json; for Python callers such as a notebook, whose process must not hang
    with the run. The output is copied to sys.stdout as it comes (a notebook's cell shows it).
    RuntimeError if the run fails (its output says why)."""
    import subprocess
    import tempfile

    run_dir = pathlib.Path(run_dir)
    with tempfile.TemporaryDirectory() as folder:
        saved = pathlib.Path(folder) / "config.yaml"
        saved.write_text(yaml.safe_dump(config.to_dict(), sort_keys=False))
        command = [sys.executable, "-m", "pi_jax.train", "--config", str(saved), "--run-dir", str(run_dir)]
        command += ["--stall-min", f"{stall_minutes:g}", *([] if progress else ["--no-progress"])]
        with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT) as child:
            while chunk := child.stdout.read1(1 << 12):
                sys.stdout.write(chunk.decode(errors="replace"))
                sys.stdout.flush()
        if child.returncode != 0:
            raise RuntimeError(f"training {run_dir} failed: train.py exited with {child.returncode}")
    return json.loads((run_dir / "summary.json").read_text())


def main(argv: list[str] | None = None) -> int:
    pi_jax.setup()  # before jax starts: XLA's CPU flags, MuJoCo's GL backend, the stderr filter
    parser = build_parser()
    args = parser.parse_args(argv)
    # Reuse compiled programs across runs of the same config (jax's persistent cache);
    # jax reads this when it is first imported.
    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(pathlib.Path.home() / ".cache" / "pi_jax" / "xla"))
    stop_with_watcher()
    try:
        check_limits(args.stall_min, args.max_stalls)
        config, run_dir = choose_run(args)
        if args.stall_min > 0:  # watched: the training runs in a child process (pi_jax.run.supervisor)
            return supervise(training_commands(args, run_dir), run_dir, args.stall_min * 60, args.max_stalls)
        from pi_jax.models import lstm_path
        from pi_jax.run.experiment import train  # imports jax: only once the input is known good

        lstm_path.check_setting()

        _, summary = train(
            config, run_dir, resume=bool(args.resume), from_update=args.from_update, progress=not args.no_progress
        )
    except UserError as error:  # bad input, or a checkpoint that cannot be read
        exit_with_error(parser, error)
    except RunStalled as error:
        print(f"\npi_jax: {error}", file=sys.stderr, flush=True)  # past a progress bar left mid-line
        return 1
    return 1 if summary["status"] == "diverged" else 0


if __name__ == "__main__":
    sys.exit(main())
