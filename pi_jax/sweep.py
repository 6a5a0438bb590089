"""`python -m pi_jax.sweep SWEEP`: a grid of training runs, each an ordinary run directory.

A sweep file (YAML; a name such as `table1` means `configs/sweeps/table1.yaml`):

    base: paper              # the preset (or config file) every cell starts from
    out: results/table1      # one run directory per cell in here
    seeds: 5                 # seeds per cell (default: the base's)
    steps: 2e6               # env steps per seed (default: the base's)
    set: {num_envs: 32}      # config keys fixed for every cell (optional)
    grid:                    # every combination of these; a list of such
      env: [hopper, walker2d]    # mappings is the union of their grids
      policy: [pi, mlp]

Cell `<out>/<env>-<policy>[-<algorithm>][-<key>=<value>...]` (every grid key other than
env and policy is named) holds exactly what `python train.py` writes for that config, then
`eval.json` from `python -m pi_jax.evaluate`. The same command again skips completed cells,
continues interrupted ones from their latest checkpoint, restarts nothing that finished, and
refuses (exit 2, before anything runs) a cell whose directory holds a run of another config.

Cells are submitit jobs. `--executor local` (the default) runs them as subprocesses of this
machine, `--parallel` at a time (default 1: one run already uses every core of a CPU).
`--executor slurm` submits them as one SLURM job array (`--slurm KEY=VALUE` is passed to
submitit as `slurm_KEY`, e.g. `--slurm partition=gpu`); a cell warned of its time limit or
preempted saves its checkpoint and is requeued, and resumes where it stopped.

A training process whose `metrics.csv` stops growing (XLA's CPU runtime can hang in a chunk,
every thread idle) is killed after `--stall-min` minutes, or 20 times the median gap between
its chunks if that is longer, and the cell continues from its last checkpoint, up to
MAX_STALLS times.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import math
import pathlib
import shlex
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import yaml

from pi_jax import config as config_lib
from pi_jax.config import Config, ConfigError, step_count
from pi_jax.errors import UserError, exit_with_error, first_line
from pi_jax.run.directory import LOCK_FILE, holder, load_run_config, read_metrics, saved_updates
from pi_jax.run.watchdog import STALL_FACTOR, Stalled, Watchdog, file_size, seconds_text

SWEEP_DIR = config_lib.CONFIG_DIR / "sweeps"
SWEEP_KEYS = ("base", "out", "seeds", "steps", "set", "grid")
NAMED_FIRST = ("env", "policy", "algorithm")
"""Grid keys that form the start of a cell's name, in this order, without `key=`."""
STATES = ("pending", "running", "interrupted", "completed", "diverged")
STALL_MINUTES = 15.0
"""Default `--stall-min`: far above the import and compile before a run's first chunk (1-2 min)."""
MAX_STALLS = 3


@dataclasses.dataclass(frozen=True)
class Cell:
    """One run of a sweep: its name, directory and config (as it will run)."""

    name: str
    run_dir: pathlib.Path
    config: Config
    values: Mapping[str, Any]
    """The config keys this cell sets (the sweep's `set`, then its grid values)."""
    base: str

    def train_args(self) -> list[str]:
        """`train.py` arguments of a new run of this cell."""
        args = ["--config", self.base]
        for key, value in self.values.items():
            if key in ("env", "policy"):
                args += [f"--{key}", str(value)]
            else:
                args += ["--set", f"{key}={_yaml_value(value)}"]
        steps = self.config.total_steps
        return args + [
            "--seeds",
            str(self.config.seeds),
            "--steps",
            str(steps),
            "--run-dir",
            str(self.run_dir),
            "--no-progress",
        ]

    def resume_args(self) -> list[str]:
        return ["--resume", str(self.run_dir), "--steps", str(self.config.total_steps), "--no-progress"]

    def evaluate_args(self) -> list[str]:
        return [str(self.run_dir)]


@dataclasses.dataclass(frozen=True)
class Sweep:
    path: pathlib.Path
    out: pathlib.Path
    cells: list[Cell]


def _yaml_value(value: Any) -> str:
    """A value as `--set` reads it back (YAML): 3e-4 -> 0.0003, (16, 16) -> [16, 16]."""
    if isinstance(value, str):
        return value
    return json.dumps(list(value) if isinstance(value, tuple) else value)


def _name_part(key: str, value: Any) -> str:
    text = ",".join(map(str, value)) if isinstance(value, (list, tuple)) else str(value)
    return text if key in NAMED_FIRST else f"{key}={text}"


def sweep_path(name_or_path: str) -> pathlib.Path:
    path = pathlib.Path(name_or_path)
    if path.is_file():
        return path
    candidate = SWEEP_DIR / f"{name_or_path}.yaml"
    if path.suffix == "" and candidate.is_file():
        return candidate
    raise ConfigError(
        f"cannot read sweep file {name_or_path!r}: no such file "
        f"(sweeps in configs/sweeps: {', '.join(sorted(p.stem for p in SWEEP_DIR.glob('*.yaml')))})"
    )


def grid_points(grid: Any) -> Iterator[dict[str, Any]]:
    """Each combination of a grid (a mapping of key -> list), or of a list of grids in turn."""
    grids = grid if isinstance(grid, list) else [grid]
    for entry in grids:
        if not isinstance(entry, dict) or not entry:
            raise ConfigError(f"sweep grid entries must be mappings of config keys to lists of values, got {entry!r}")
        for key in entry:
            if key in ("seeds", "total_steps"):
                raise ConfigError(f"sweep grid key {key!r}: give seeds and steps at the top of the sweep file")
            if key not in config_lib.FIELDS:
                raise ConfigError(
                    f"unknown config key {key!r} in the sweep grid; valid keys: {', '.join(config_lib.FIELDS)}"
                )
        values = [v if isinstance(v, list) else [v] for v in entry.values()]
        for combo in itertools.product(*values):
            yield dict(zip(entry, combo))


def load_sweep(name_or_path: str, out: str | None = None, steps: int | None = None, seeds: int | None = None) -> Sweep:
    """Reads and validates a sweep file into its cells; ConfigError (one line) if it cannot run."""
    path = sweep_path(name_or_path)
    try:
        spec = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as error:
        raise ConfigError(f"cannot read sweep file {str(path)!r}: {first_line(error)}") from None
    if not isinstance(spec, dict):
        raise ConfigError(f"sweep file {str(path)!r} must hold a mapping with keys {', '.join(SWEEP_KEYS)}")
    unknown = sorted(set(spec) - set(SWEEP_KEYS))
    if unknown:
        raise ConfigError(
            f"unknown key {unknown[0]!r} in sweep file {str(path)!r}; valid keys: {', '.join(SWEEP_KEYS)}"
        )
    for key in ("out", "grid"):
        if key not in spec:
            raise ConfigError(f"sweep file {str(path)!r} has no {key!r}")
    fixed = spec.get("set") or {}
    if not isinstance(fixed, dict):
        raise ConfigError(f"'set' in sweep file {str(path)!r} must be a mapping of config keys to values")
    base_name = str(spec.get("base", "paper"))
    base = config_lib.load(base_name)
    totals = {}
    if steps is not None or spec.get("steps") is not None:
        totals["total_steps"] = steps if steps is not None else _steps(spec["steps"])
    if seeds is not None or spec.get("seeds") is not None:
        totals["seeds"] = seeds if seeds is not None else spec["seeds"]
    out_dir = pathlib.Path(out if out is not None else spec["out"])

    cells, seen = [], {}
    for point in grid_points(spec["grid"]):
        values = {**fixed, **point}
        try:
            cell_config = config_lib.as_run(config_lib.from_dict({**values, **totals}, base=base))
        except ConfigError as error:
            raise ConfigError(f"sweep cell {point}: {error}") from None
        named = {"env": cell_config.env, "policy": cell_config.policy, **point}
        order = [k for k in NAMED_FIRST if k in named] + [k for k in point if k not in NAMED_FIRST]
        name = "-".join(_name_part(k, named[k]) for k in order)
        if name in seen:
            raise ConfigError(f"sweep file {str(path)!r} lists cell {name!r} twice ({seen[name]} and {point})")
        seen[name] = point
        cells.append(Cell(name, out_dir / name, cell_config, values, base_name))
    return Sweep(path, out_dir, cells)


def _steps(value: Any) -> int:
    return step_count(str(value))


# ----------------------------------------------------------------------------- status


@dataclasses.dataclass(frozen=True)
class CellStatus:
    state: str
    """One of STATES."""
    env_steps: int
    """Env steps per seed with metrics written."""
    final_reward: float
    """Mean over seeds: the summary's final reward, or (unfinished) each seed's latest return."""
    evaluated: bool
    resumable: bool
    """Holds a checkpoint to continue from."""
    pid: int | None = None
    """The process training it, when running."""


def _has_files(run_dir: pathlib.Path) -> bool:
    return run_dir.is_dir() and any(p.name != LOCK_FILE for p in run_dir.iterdir())


def _read_summary(run_dir: pathlib.Path) -> dict | None:
    try:
        return json.loads((run_dir / "summary.json").read_text())
    except (OSError, ValueError):
        return None


def _progress(run_dir: pathlib.Path) -> tuple[int, float]:
    """(env steps per seed, mean over seeds of each seed's latest return) from metrics.csv."""
    try:
        rows = read_metrics(run_dir)
    except (OSError, ValueError, KeyError):
        return 0, math.nan
    latest = {}
    for row in rows:
        if not math.isnan(row["episode_return"]):
            latest[row["seed"]] = row["episode_return"]
    steps = int(max((row["env_steps"] for row in rows), default=0))
    return steps, (sum(latest.values()) / len(latest) if latest else math.nan)


def cell_status(cell: Cell) -> CellStatus:
    """What the cell's directory holds now."""
    run_dir = cell.run_dir
    pid = holder(run_dir)
    if not _has_files(run_dir):
        return CellStatus("running" if pid else "pending", 0, math.nan, False, False, pid)
    steps, latest = _progress(run_dir)
    summary = _read_summary(run_dir)
    resumable = bool(saved_updates(run_dir))
    evaluated = (run_dir / "eval.json").is_file()
    if pid is not None:
        return CellStatus("running", steps, latest, evaluated, resumable, pid)
    if summary is not None and summary.get("status") == "diverged":
        return CellStatus("diverged", steps, _final(summary), evaluated, resumable)
    if (
        summary is not None
        and summary.get("status") == "completed"
        and summary.get("env_steps_per_seed", 0) >= cell.config.env_steps_per_seed
    ):
        return CellStatus("completed", steps, _final(summary), evaluated, resumable)
    return CellStatus("interrupted", steps, latest, evaluated, resumable)


def _final(summary: dict) -> float:
    value = (summary.get("mean") or {}).get("final_reward")
    return math.nan if value is None else float(value)


def check_config(cell: Cell) -> None:
    """ConfigError if the cell's directory holds a run of another config."""
    if not (cell.run_dir / "config.yaml").is_file():
        return
    from pi_jax.train import first_conflict  # the rule of train.py --resume: only total_steps may change

    saved = load_run_config(cell.run_dir)
    key = first_conflict(saved, cell.config, config_lib.FIELDS)
    if key:
        raise ConfigError(
            f"cell {cell.name}: {str(cell.run_dir)!r} holds a run with {key}={getattr(saved, key)!r}, "
            f"but the sweep asks for {key}={getattr(cell.config, key)!r}; "
            "move that directory away or change the sweep's 'out'"
        )


def next_step(cell: Cell, status: CellStatus) -> str | None:
    """What running the cell does now: train, resume, restart, evaluate, or None (nothing)."""
    if status.state == "pending":
        return "train"
    if status.state == "interrupted":
        return "resume" if status.resumable else "restart"
    if status.state == "completed" and not status.evaluated:
        return "evaluate"
    return None


# ----------------------------------------------------------------------------- the job


PYTHON_TRAIN = [sys.executable, "-m", "pi_jax.train"]
"""`python train.py` (train.py is a two-line wrapper of pi_jax.train) from any directory."""
PYTHON_EVALUATE = [sys.executable, "-m", "pi_jax.evaluate"]


def commands(cell: Cell, step: str) -> list[list[str]]:
    """The commands that take a cell from `step` to completed, evaluated."""
    train = {"train": cell.train_args, "restart": cell.train_args, "resume": cell.resume_args}
    out = [PYTHON_TRAIN + train[step]()] if step in train else []
    return out + [PYTHON_EVALUATE + cell.evaluate_args()]


def shown(command: Sequence[str]) -> str:
    """A command as a person would type it from the repository's root."""
    if list(command[:3]) == PYTHON_TRAIN:
        command = ["python", "train.py", *command[3:]]
    elif list(command[:3]) == PYTHON_EVALUATE:
        command = ["python", "-m", "pi_jax.evaluate", *command[3:]]
    return shlex.join(command)


class CellJob:
    """The submitit job of one cell: runs its commands as child processes, in order.

    The next step is read from the directory when the job starts, so a requeued job
    continues from the latest checkpoint. When submitit warns of a time limit or a
    preemption (`checkpoint`), the training process is asked to stop (SIGTERM: it saves
    after its current chunk) and the same job is requeued. A training process that stalls
    (`Watchdog`, `stall_seconds`; None: never) is killed and the cell continued, at most
    `max_stalls` times.
    """

    def __init__(self, cell: Cell, stall_seconds: float | None = STALL_MINUTES * 60, max_stalls: int = MAX_STALLS):
        self.cell = cell
        self.stall_seconds = stall_seconds
        self.max_stalls = max_stalls
        self._child: subprocess.Popen | None = None

    def __getstate__(self):
        return {**self.__dict__, "_child": None}

    def __call__(self) -> str:
        """What happened: the cell's state, and any stalls on the way."""
        check_config(self.cell)
        stalls = 0
        while True:
            try:
                outcome = self._run_steps()
                if stalls:
                    times = "once" if stalls == 1 else f"{stalls} times"
                    return f"{outcome}; stalled {times}, killed and continued from its last checkpoint"
                return outcome
            except Stalled as stall:
                stalls += 1
                if stalls > self.max_stalls:
                    raise RuntimeError(f"cell {self.cell.name}: stalled {stalls} times; the last: {stall}") from None
                print(
                    f"pi_jax.sweep: {self.cell.name}: {stall}; continuing from its last checkpoint "
                    f"(stall {stalls} of at most {self.max_stalls})",
                    flush=True,
                )

    def _run_steps(self) -> str:
        """Takes the cell from what its directory holds to completed and evaluated."""
        status = cell_status(self.cell)
        if status.state == "running":
            return f"running elsewhere (pid {status.pid})"
        step = next_step(self.cell, status)
        if step is None:
            return status.state
        if step == "restart":  # nothing to continue from: a run that stopped before its first checkpoint
            print(f"pi_jax.sweep: {self.cell.run_dir} holds no checkpoint; starting it again", flush=True)
            shutil.rmtree(self.cell.run_dir)
        for command in commands(self.cell, step):
            print(f"pi_jax.sweep: {shown(command)}", flush=True)
            training = command[:3] == PYTHON_TRAIN
            code = self._run(command, watched=training)
            state = cell_status(self.cell).state
            if training and state == "diverged":
                return state
            if code != 0:
                raise RuntimeError(f"cell {self.cell.name}: {shown(command)} exited with {code}")
            if state != "completed":  # stopped by a signal: it saved, and the next run continues it
                raise RuntimeError(f"cell {self.cell.name}: {shown(command)} stopped before the end ({state})")
        return "completed"

    def _run(self, command: list[str], watched: bool) -> int:
        """Runs `command` to its end; Stalled if `watched` and its metrics stop growing."""
        metrics = self.cell.run_dir / "metrics.csv"
        self._child = subprocess.Popen(command)
        watchdog = Watchdog(self.stall_seconds, file_size(metrics), time.monotonic()) if self.stall_seconds else None
        try:
            # Polled rather than a blocking wait(): `checkpoint` runs in a signal handler on this
            # thread, and its own wait() would find a blocking one's lock held.
            while (code := self._child.poll()) is None:
                time.sleep(0.5)
                if watched and watchdog is not None:
                    now = time.monotonic()
                    watchdog.observe(now, file_size(metrics))
                    if watchdog.stalled(now):
                        pid = self._child.pid
                        self._kill_child()
                        raise Stalled(
                            f"no new metrics for {seconds_text(watchdog.quiet_for(now))} "
                            f"(limit {seconds_text(watchdog.limit())}); killed the training process (pid {pid})"
                        )
            return code
        except KeyboardInterrupt:  # cancelled: let the run save its checkpoint first
            self._stop_child()
            raise
        finally:
            self._child = None

    def _kill_child(self) -> None:
        """SIGKILL: a stalled process may not reach Python to handle SIGTERM; its run directory
        keeps its last checkpoint, and the lock goes with the process."""
        self._child.kill()
        self._child.wait()

    def _stop_child(self, timeout: float = 600.0) -> None:
        child = self._child
        if child is not None and child.poll() is None:
            child.send_signal(signal.SIGTERM)
            try:
                child.wait(timeout)
            except subprocess.TimeoutExpired:
                pass

    def checkpoint(self):
        """Called by submitit on a time limit or preemption warning, before it requeues the job.

        The warning may come more than once (SLURM signals every step of the job); the job is
        about to end, so later ones are ignored rather than handled inside this one.
        """
        import submitit

        signal.signal(submitit.JobEnvironment._usr_sig(), signal.SIG_IGN)
        self._stop_child()
        return submitit.helpers.DelayedSubmission(CellJob(self.cell, self.stall_seconds, self.max_stalls))


# ----------------------------------------------------------------------------- the command


def status_table(cells: Sequence[Cell]) -> str:
    """A table of every cell: state, env steps per seed done/target, final reward so far, eval."""
    rows = [("cell", "state", "env steps/seed", "final reward", "eval")]
    statuses = [cell_status(cell) for cell in cells]  # each reads the cell's metrics.csv: once
    for cell, status in zip(cells, statuses):
        state = status.state + (f" (pid {status.pid})" if status.state == "running" else "")
        reward = "-" if math.isnan(status.final_reward) else f"{status.final_reward:.1f}"
        rows.append(
            (
                cell.name,
                state,
                f"{status.env_steps:,}/{cell.config.env_steps_per_seed:,}",
                reward,
                "yes" if status.evaluated else "-",
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = [
        "  ".join(text.ljust(w) if i < 2 else text.rjust(w) for i, (text, w) in enumerate(zip(row, widths)))
        for row in rows
    ]
    counts = {s: sum(status.state == s for status in statuses) for s in STATES}
    return "\n".join(lines + ["", ", ".join(f"{n} {s}" for s, n in counts.items() if n)])


def planned(cells: Sequence[Cell]) -> list[tuple[Cell, str]]:
    """(cell, next step) of every cell that has something to do, in the sweep's order."""
    out = []
    for cell in cells:
        status = cell_status(cell)
        step = None if status.state == "running" else next_step(cell, status)
        if step is not None:
            out.append((cell, step))
    return out


def make_executor(kind: str, folder: pathlib.Path, parallel: int, timeout_min: int, slurm: Mapping[str, Any]):
    """A submitit executor: local subprocesses, or a SLURM array of `parallel` at a time."""
    import submitit

    executor = submitit.AutoExecutor(folder=folder, cluster=kind, slurm_max_num_timeout=100)
    params: dict[str, Any] = {"timeout_min": timeout_min, "name": "pi_jax.sweep"}
    if kind == "slurm":
        params["slurm_array_parallelism"] = parallel
        params.update({f"slurm_{key}": value for key, value in slurm.items()})
    try:
        executor.update_parameters(**params)
    except (ValueError, TypeError) as error:
        raise ConfigError(f"--slurm: {first_line(error)}") from None
    return executor


def run_local(
    executor, todo: Sequence[tuple[Cell, str]], parallel: int, stall_seconds: float | None, poll_seconds: float = 2.0
) -> None:
    """Runs the cells `parallel` at a time, reporting each as it starts and ends."""
    waiting = list(todo)
    running: list[tuple[Cell, Any]] = []
    finished = 0
    try:
        while waiting or running:
            while waiting and len(running) < parallel:
                cell, step = waiting.pop(0)
                job = executor.submit(CellJob(cell, stall_seconds))
                running.append((cell, job))
                print(
                    f"pi_jax.sweep: [{finished + len(running)}/{len(todo)}] {cell.name}: {step} "
                    f"(log: {job.paths.stdout})",
                    flush=True,
                )
            time.sleep(poll_seconds)
            for cell, job in [r for r in running if r[1].done()]:
                running.remove((cell, job))
                finished += 1
                print(f"pi_jax.sweep: {cell.name}: {_outcome(cell, job)}", flush=True)
    except KeyboardInterrupt:
        print(
            "\npi_jax.sweep: stopping; each running cell saves a checkpoint after its current chunk "
            "(Ctrl-C again to stop at once). Run the same command to continue.",
            file=sys.stderr,
            flush=True,
        )
        for _, job in running:
            job.cancel()
        wait_until_saved([cell for cell, _ in running])
        raise


def _outcome(cell: Cell, job) -> str:
    status = cell_status(cell)
    reward = "" if math.isnan(status.final_reward) else f", final reward {status.final_reward:.1f}"
    try:
        result = job.result()
    except Exception as error:  # submitit's error holds the job's traceback; its last line says why
        lines = [line for line in str(error).splitlines() if line.strip()] or ["unknown error"]
        reason = lines[-1].strip().removeprefix("RuntimeError: ")
        return f"failed ({reason}); {status.state}{reward}; log: {job.paths.stdout}"
    _, _, note = str(result).partition("; ")  # CellJob's account past the state, e.g. a stall
    return f"{status.state}{reward}" + (f"; {note}; log: {job.paths.stdout}" if note else "")


def wait_until_saved(cells: Sequence[Cell]) -> None:
    """Waits until no process trains any of `cells` (they save, then release their lock)."""
    while any(holder(cell.run_dir) is not None for cell in cells):
        time.sleep(0.5)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m pi_jax.sweep", description=__doc__.splitlines()[0])
    parser.add_argument("sweep", help="a sweep file, or the name of one in configs/sweeps/ (e.g. table1)")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--status", action="store_true", help="print each cell's state and stop")
    mode.add_argument("--dry-run", action="store_true", help="print what would run and stop")
    parser.add_argument("--out", help="folder of the cells (default: the sweep file's 'out')")
    parser.add_argument("--steps", metavar="N", help="env steps per seed of every cell (default: the sweep file's)")
    parser.add_argument("--seeds", type=int, help="seeds per cell (default: the sweep file's)")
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
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        steps = _steps(args.steps) if args.steps is not None else None
        if args.parallel is not None and args.parallel < 1:
            raise ConfigError(f"--parallel must be at least 1, got {args.parallel}")
        if not (args.stall_min >= 0 and math.isfinite(args.stall_min)):
            raise ConfigError(f"--stall-min must be a number of minutes, 0 or more, got {args.stall_min}")
        stall_seconds = args.stall_min * 60 or None
        slurm = dict(_slurm_option(text) for text in args.slurm)
        if slurm and args.executor != "slurm":
            raise ConfigError("--slurm needs --executor slurm")
        sweep = load_sweep(args.sweep, out=args.out, steps=steps, seeds=args.seeds)
        for cell in sweep.cells:
            check_config(cell)
    except UserError as error:
        exit_with_error(parser, error)
    if args.status:
        print(status_table(sweep.cells))
        return 0
    todo = planned(sweep.cells)
    if args.dry_run:
        for cell, step in todo:
            print(f"{cell.name}: {step}")
            for command in commands(cell, step):
                print(f"  {shown(command)}")
        print(f"{len(todo)} of {len(sweep.cells)} cells to run")
        return 0
    if not todo:
        print(status_table(sweep.cells))
        return 0
    parallel = args.parallel or (1 if args.executor == "local" else len(todo))
    try:
        executor = make_executor(args.executor, sweep.out / ".submitit", parallel, args.timeout_min, slurm)
    except UserError as error:
        exit_with_error(parser, error)
    if args.executor == "slurm":
        with executor.batch():
            jobs = [executor.submit(CellJob(cell, stall_seconds)) for cell, _ in todo]
        again = shlex.join(["python", "-m", "pi_jax.sweep", args.sweep, *(["--out", args.out] if args.out else [])])
        print(
            f"pi_jax.sweep: submitted {len(jobs)} cells as SLURM job array {jobs[0].job_id.split('_')[0]} "
            f"({parallel} at a time); follow them with: {again} --status"
        )
        return 0
    previous = signal.signal(signal.SIGTERM, _interrupt)  # `kill` stops the sweep as Ctrl-C does
    try:
        run_local(executor, todo, parallel, stall_seconds)
    except KeyboardInterrupt:
        print(status_table(sweep.cells))
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(status_table(sweep.cells))
    states = {cell_status(cell).state for cell in sweep.cells}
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
