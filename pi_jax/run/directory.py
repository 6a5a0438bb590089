"""The run directory: files a person and a program can read, written as training goes.

RUN_DIR/config.yaml     the fully resolved config
RUN_DIR/metrics.csv     one row per (update, seed), appended after every chunk
RUN_DIR/summary.json    totals and the paper's Table-1 metrics, written at the end
RUN_DIR/tensorboard/seed_<s>/   TensorBoard event files of the same curves
RUN_DIR/.lock           held (flock) by the process training the run, which it names
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import json
import math
import os
import pathlib
from collections.abc import Mapping
from typing import Any

import numpy as np
import yaml

from pi_jax import config as config_lib
from pi_jax.config import Config, ConfigError

DIAGNOSTIC_COLUMNS = (
    *(
        f"{what}_{group}"
        for what in ("grad_norm", "update_norm")
        for group in ("linear", "nonlinear", "lstm", "value", "log_std")
    ),
    *(f"action_change_{branch}" for branch in ("linear", "nonlinear", "lstm")),
    "final_kl",
    "exact_kl",
    "kl_past_target",
    "steps_taken",
)
"""What each update did, branch by branch (pi_jax.learners.onpolicy.diagnostics.COLUMNS, named here
too so that reading a run directory needs no jax)."""
METRIC_COLUMNS = (
    "episode_return",
    "episode_length",
    "episodes",
    "terminations",
    "loss",
    "policy_loss",
    "value_loss",
    "entropy",
    "approx_kl",
    "clip_fraction",
    "log_std",
    "learning_rate",
    *DIAGNOSTIC_COLUMNS,
)
"""Per (update, seed); the diagnostics of what the update did: pi_jax.learners.onpolicy.diagnostics."""
CSV_COLUMNS = ("update", "env_steps", "seed", *METRIC_COLUMNS, "wall_seconds")
CSV_HEADER = ",".join(CSV_COLUMNS) + "\n"


def write_atomic(path: pathlib.Path, text: str) -> None:
    """Writes `text` so that `path` is either the old file or the whole new one."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_json(path: pathlib.Path, value: Any) -> None:
    """Writes `value` as indented JSON, atomically (`write_atomic`); NaN becomes null."""
    write_atomic(path, json.dumps(_jsonable(value), indent=2) + "\n")


def write_config(run_dir: pathlib.Path, config: Config) -> None:
    """RUN_DIR/config.yaml: every key of `config`, in the order Config defines them."""
    write_atomic(run_dir / "config.yaml", yaml.safe_dump(config.to_dict(), sort_keys=False))


def load_run_config(run_dir: str | pathlib.Path) -> Config:
    """The saved config of a run directory; ConfigError if it is not one."""
    path = pathlib.Path(run_dir) / "config.yaml"
    if not path.is_file():
        raise ConfigError(f"{str(run_dir)!r} is not a pi_jax run directory (no config.yaml)")
    return config_lib.load_saved(path)


LOCK_FILE = ".lock"
CHECKPOINT_DIR = "checkpoints"


def read_summary(run_dir: str | pathlib.Path) -> dict | None:
    """The run's summary.json as its last process wrote it, or None (none yet, or unreadable)."""
    try:
        return json.loads((pathlib.Path(run_dir) / "summary.json").read_text())
    except (OSError, ValueError):
        return None


def saved_updates(run_dir: str | pathlib.Path) -> list[int]:
    """The updates with a finished checkpoint in RUN_DIR/checkpoints/, oldest first.

    Orbax writes a checkpoint under a temporary name and renames it to the bare update
    number when it is whole, so only those names count (whether each reads back whole
    is `pi_jax.run.checkpoints.check_readable`'s question).
    """
    folder = pathlib.Path(run_dir) / CHECKPOINT_DIR
    if not folder.is_dir():
        return []
    return sorted(int(p.name) for p in folder.iterdir() if p.is_dir() and p.name.isdigit())


@contextlib.contextmanager
def exclusive(run_dir: pathlib.Path):
    """Holds RUN_DIR/.lock while the block runs: one process trains a run directory at a time.

    The lock is the kernel's (flock), so it is released however the process ends,
    SIGKILL included; the file keeps the pid of its last holder for `holder`.
    """
    run_dir.mkdir(parents=True, exist_ok=True)
    with open(run_dir / LOCK_FILE, "a+") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.seek(0)
            raise _busy(run_dir, lock.read().strip() or "unknown") from None
        lock.truncate(0)
        lock.write(f"{os.getpid()}\n")
        lock.flush()
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _busy(run_dir, pid) -> ConfigError:
    return ConfigError(
        f"run directory {str(run_dir)!r} is being trained by another process (pid {pid}); wait for it or stop it first"
    )


def refuse_if_trained_elsewhere(run_dir: str | pathlib.Path) -> None:
    """ConfigError if another process holds RUN_DIR/.lock now (`exclusive` would refuse)."""
    pid = holder(run_dir)
    if pid is not None:
        raise _busy(run_dir, pid if pid > 0 else "unknown")


def holder(run_dir: str | pathlib.Path) -> int | None:
    """The pid of the process training `run_dir` now, or None when none is."""
    path = pathlib.Path(run_dir) / LOCK_FILE
    try:
        lock = open(path)
    except FileNotFoundError:
        return None
    with lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            text = lock.read().strip()
            return int(text) if text.isdigit() else -1
        fcntl.flock(lock, fcntl.LOCK_UN)
        return None


def default_run_dir(config: Config, timestamp: str) -> pathlib.Path:
    algorithm = "" if config.algorithm == "ppo" else f"-{config.algorithm}"
    return pathlib.Path("runs") / f"{config.env}-{config.policy}{algorithm}-{timestamp}"


class RunWriter:
    """Appends metrics rows, TensorBoard scalars and the summary of one run."""

    def __init__(
        self,
        run_dir: pathlib.Path,
        config: Config,
        tensorboard: bool = True,
        resume_after_update: int | None = None,
    ):
        """Starts a new run directory, or, with `resume_after_update`, continues one:
        rows of later updates (written after that checkpoint) are dropped first."""
        self.run_dir = pathlib.Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.config = config
        write_config(self.run_dir, config)
        metrics_path = self.run_dir / "metrics.csv"
        if resume_after_update is None:
            write_atomic(metrics_path, CSV_HEADER)
        else:
            keep_metrics_until(metrics_path, resume_after_update)
        self._csv_file = open(metrics_path, "a", newline="")
        self._csv = csv.writer(self._csv_file)
        self._tensorboard = []
        if tensorboard:
            from tensorboardX import SummaryWriter

            self._tensorboard = [
                SummaryWriter(str(self.run_dir / "tensorboard" / f"seed_{seed}")) for seed in config.seed_numbers
            ]

    def append(self, first_update: int, metrics: Mapping[str, np.ndarray], wall_seconds: float):
        """Writes rows for metrics of shape [S, K]: K updates from `first_update` (1-based)."""
        num_seeds, num_updates = np.asarray(metrics["episodes"]).shape
        for k in range(num_updates):
            update = first_update + k
            env_steps = update * self.config.steps_per_update
            for s in range(num_seeds):
                values = {name: float(np.asarray(metrics[name])[s, k]) for name in METRIC_COLUMNS}
                if values["episodes"] == 0:
                    values["episode_return"] = values["episode_length"] = math.nan
                self._csv.writerow(
                    [update, env_steps, self.config.seed_numbers[s]]
                    + [_format(values[name]) for name in METRIC_COLUMNS]
                    + [f"{wall_seconds:.2f}"]
                )
                if self._tensorboard:
                    board = self._tensorboard[s]
                    for name, value in values.items():
                        if not math.isnan(value):
                            board.add_scalar(f"train/{name}", value, env_steps)
        self._csv_file.flush()
        for board in self._tensorboard:
            board.flush()

    def write_summary(self, summary: Mapping[str, Any]) -> None:
        write_json(self.run_dir / "summary.json", summary)

    def close(self) -> None:
        self._csv_file.close()
        for board in self._tensorboard:
            board.close()


def _format(value: float) -> str:
    if math.isnan(value):
        return ""
    return str(int(value)) if float(value).is_integer() and abs(value) < 1e15 else f"{value:.9g}"  # float32 round-trips


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return None if math.isnan(float(value)) else float(value)
    if isinstance(value, np.integer):
        return int(value)
    return value


def metric_lines(path: pathlib.Path) -> list[str]:
    """The whole rows of a metrics.csv as text lines in CSV_COLUMNS, without a last row cut short
    (a process killed while it wrote): the rows of a run written before a column existed get that
    column empty."""
    lines = path.read_text().splitlines(keepends=True) if path.exists() else []
    has_header = bool(lines) and lines[0].startswith(CSV_COLUMNS[0] + ",")
    columns = lines[0].strip().split(",") if has_header else list(CSV_COLUMNS)
    whole = [line for line in lines[int(has_header) :] if line.strip() and line.endswith("\n")]
    if columns == list(CSV_COLUMNS):
        return whole
    rows = [dict(zip(columns, line.rstrip("\n").split(","))) for line in whole]
    return [",".join(row.get(name, "") for name in CSV_COLUMNS) + "\n" for row in rows]


def keep_metrics_until(path: pathlib.Path, last_update: int) -> None:
    """Rewrites metrics.csv (atomically) in CSV_COLUMNS without the rows of updates after
    `last_update` and without a torn last row (`metric_lines`)."""
    kept = [line for line in metric_lines(path) if int(line.split(",", 1)[0]) <= last_update]
    write_atomic(path, CSV_HEADER + "".join(kept))


def read_metrics(run_dir: str | pathlib.Path) -> list[dict[str, Any]]:
    """Reads metrics.csv back as a list of dicts (empty cells become NaN)."""
    with open(pathlib.Path(run_dir) / "metrics.csv", newline="") as f:
        return [{k: (float(v) if v != "" else math.nan) for k, v in row.items()} for row in csv.DictReader(f)]
