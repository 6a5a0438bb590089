"""`python -m pi_jax.sweep SWEEP`: a grid of training runs, each an ordinary run directory.

A sweep file (YAML; a name such as `table1` means `configs/sweeps/table1.yaml`) names a base
preset, a grid of config values, the seeds, the steps and an output folder (its format:
pi_jax.jobs.grid). Cell `<out>/<env>-<policy>[-<algorithm>][-<key>=<value>...]` (every grid
key other than env and policy is named) holds exactly what `python train.py` writes for that
config, then `eval.json` from `python -m pi_jax.evaluate`. The same command again skips completed cells,
continues interrupted ones from their latest checkpoint, restarts nothing that finished, and
refuses (exit 2, before anything runs) a cell whose directory holds a run of another config.
`--cells PATTERN ...` takes only the cells whose names match (shell-style: `'Walker2d-v5-*'`),
to run, order or inspect part of a sweep. `--seeds 2 --first-seed 3` trains seeds 3-4 of each
cell, in `<out>/parts/seeds-3-4/`: a cell too long for one sitting trains as such parts, which
`python -m pi_jax.merge` joins into the cell's directory.

Cells are submitit jobs. `--executor local` (the default) runs them as subprocesses of this
machine, `--parallel` at a time (default 1: one run already uses every core of a CPU).
`--executor slurm` submits them as one SLURM job array (`--slurm KEY=VALUE` is passed to
submitit as `slurm_KEY`, e.g. `--slurm partition=gpu`); a cell warned of its time limit or
preempted saves its checkpoint and is requeued, and resumes where it stopped.

Each cell's `train.py` watches its own training process for stalls, as every `train.py` run does
(`--stall-min` is passed on; the rule: pi_jax.run.watchdog).
"""

from __future__ import annotations

import argparse
import shlex
import signal
import sys
from typing import Any

import yaml

import pi_jax
from pi_jax.config import ConfigError
from pi_jax.errors import UserError, exit_with_error
from pi_jax.jobs.cell_job import CellJob, commands, shown
from pi_jax.jobs.executors import make_executor, run_local
from pi_jax.jobs.grid import load_sweep, select_cells, steps_per_seed
from pi_jax.jobs.status import cell_status, check_config, planned, status_table
from pi_jax.run.supervisor import MAX_STALLS, STALL_MINUTES, check_limits
from pi_jax.run.watchdog import STALL_FACTOR


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m pi_jax.sweep", description=__doc__.splitlines()[0])
    parser.add_argument("sweep", help="a sweep file, or the name of one in configs/sweeps/ (e.g. table1)")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        "--status",
        action="store_true",
        help="print each cell's state, wall time and rate, the ETA of the rest, and stop",
    )
    mode.add_argument("--dry-run", action="store_true", help="print what would run and stop")
    parser.add_argument("--out", help="folder of the cells (default: the sweep file's 'out')")
    parser.add_argument(
        "--cells",
        nargs="+",
        metavar="PATTERN",
        help="only the cells whose names match one of these shell-style patterns, e.g. "
        "Hopper-v5-pi 'Walker2d-v5-*' (default: every cell)",
    )
    parser.add_argument("--steps", metavar="N", help="env steps per seed of every cell (default: the sweep file's)")
    parser.add_argument("--seeds", type=int, help="seeds per cell (default: the sweep file's)")
    parser.add_argument(
        "--first-seed",
        type=int,
        metavar="S",
        help="train seeds S.. of each cell, a part to join with python -m pi_jax.merge "
        "(default out: OUT/parts/seeds-S-LAST)",
    )
    parser.add_argument(
        "--executor",
        choices=("local", "slurm"),
        default="local",
        help="submitit executor: subprocesses here (default), or one SLURM job array",
    )
    parser.add_argument("--parallel", type=int, help="cells at once (default: 1 locally, every cell on SLURM)")
    parser.add_argument(
        "--timeout-min",
        type=int,
        default=24 * 60,
        help="time limit of one cell's job in minutes (default 1440); on SLURM a cell "
        "that reaches it saves its checkpoint and is requeued",
    )
    parser.add_argument(
        "--stall-min",
        type=float,
        default=STALL_MINUTES,
        metavar="MINUTES",
        help=f"kill a training process whose metrics.csv has not grown for this long (or {STALL_FACTOR:.0f} "
        f"times the median gap between its chunks, if longer) and continue the cell from its last "
        f"checkpoint, at most {MAX_STALLS} times (default {STALL_MINUTES:.0f}; 0: never)",
    )
    parser.add_argument(
        "--slurm",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a SLURM parameter for submitit (repeatable), e.g. partition=gpu, gpus_per_node=1",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    pi_jax.setup()  # before jax starts: XLA's CPU flags, MuJoCo's GL backend, the stderr filter
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        steps = steps_per_seed(args.steps) if args.steps is not None else None
        if args.parallel is not None and args.parallel < 1:
            raise ConfigError(f"--parallel must be at least 1, got {args.parallel}")
        check_limits(args.stall_min, MAX_STALLS)
        slurm = dict(_slurm_option(text) for text in args.slurm)
        if slurm and args.executor != "slurm":
            raise ConfigError("--slurm needs --executor slurm")
        sweep = load_sweep(args.sweep, out=args.out, steps=steps, seeds=args.seeds, first_seed=args.first_seed)
        cells = select_cells(sweep.cells, args.cells)
        for cell in cells:
            check_config(cell)
    except UserError as error:
        exit_with_error(parser, error)
    if args.status:
        print(status_table(cells))
        return 0
    todo = planned(cells)
    if args.dry_run:
        for cell, step in todo:
            print(f"{cell.name}: {step}")
            for command in commands(cell, step, args.stall_min):
                print(f"  {shown(command)}")
        print(f"{len(todo)} of {len(cells)} cells to run")
        return 0
    if not todo:
        print(status_table(cells))
        return 0
    parallel = args.parallel or (1 if args.executor == "local" else len(todo))
    try:
        executor = make_executor(args.executor, sweep.out / ".submitit", parallel, args.timeout_min, slurm)
    except UserError as error:
        exit_with_error(parser, error)
    if args.executor == "slurm":
        with executor.batch():
            jobs = [executor.submit(CellJob(cell, args.stall_min)) for cell, _ in todo]
        again = shlex.join(
            ["python", "-m", "pi_jax.sweep", args.sweep]
            + (["--out", args.out] if args.out else [])
            + (["--cells", *args.cells] if args.cells else [])
        )
        print(
            f"pi_jax.sweep: submitted {len(jobs)} cells as SLURM job array {jobs[0].job_id.split('_')[0]} "
            f"({parallel} at a time); follow them with: {again} --status"
        )
        return 0
    previous = signal.signal(signal.SIGTERM, _interrupt)  # `kill` stops the sweep as Ctrl-C does
    try:
        run_local(executor, todo, parallel, args.stall_min)
    except KeyboardInterrupt:
        print(status_table(cells))
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(status_table(cells))
    states = {cell_status(cell).state for cell in cells}
    return 0 if states <= {"completed"} else 1


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _slurm_option(text: str) -> tuple[str, Any]:
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"--slurm expects KEY=VALUE, got {text!r}")
    return key.strip(), yaml.safe_load(value)


if __name__ == "__main__":
    sys.exit(main())
