"""A sweep file and its cells: a base preset, a grid of config values (every combination; a
list of grids is their union), the seeds, the steps and an output folder (`load_sweep`).

    base: paper              # the preset (or config file) every cell starts from
    out: results/table1      # one run directory per cell in here
    seeds: 5                 # seeds per cell (default: the base's)
    steps: 2e6               # env steps per seed (default: the base's)
    set: {num_envs: 32}      # config keys fixed for every cell (optional)
    grid:                    # every combination of these; a list of such
      env: [hopper, walker2d]    # mappings is the union of their grids
      policy: [pi, mlp]

Cell `<out>/<env>-<policy>[-<algorithm>][-<key>=<value>...]`: every grid key other than env and
policy is named.
"""

from __future__ import annotations

import dataclasses
import fnmatch
import itertools
import json
import pathlib
from collections.abc import Iterator, Mapping
from typing import Any

import yaml

from pi_jax import config as config_lib
from pi_jax.config import GYMNASIUM_TASKS, Config, ConfigError, step_count
from pi_jax.errors import first_line

SWEEP_DIR = config_lib.CONFIG_DIR / "sweeps"
SWEEP_KEYS = ("base", "out", "seeds", "steps", "set", "grid")


NAMED_FIRST = ("env", "policy", "algorithm")
"""Grid keys that form the start of a cell's name, in this order, without `key=`."""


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
        first = [] if self.config.first_seed == 1 else ["--first-seed", str(self.config.first_seed)]
        return args + [
            "--seeds",
            str(self.config.seeds),
            *first,
            "--steps",
            str(steps),
            "--run-dir",
            str(self.run_dir),
            "--no-progress",
        ]

    def resume_args(self) -> list[str]:
        return ["--resume", str(self.run_dir), "--steps", str(self.config.total_steps), "--no-progress"]

    def evaluate_args(self) -> list[str]:
        """A cell on a Gymnasium task is also evaluated in Gymnasium itself (C MuJoCo)."""
        return [str(self.run_dir), *(["--gymnasium"] if self.config.env in GYMNASIUM_TASKS else [])]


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
            if key in ("seeds", "first_seed", "total_steps"):
                raise ConfigError(f"sweep grid key {key!r}: give seeds and steps at the top of the sweep file")
            if key not in config_lib.FIELDS:
                raise ConfigError(
                    f"unknown config key {key!r} in the sweep grid; valid keys: {', '.join(config_lib.FIELDS)}"
                )
        values = [v if isinstance(v, list) else [v] for v in entry.values()]
        for combo in itertools.product(*values):
            yield dict(zip(entry, combo))


def load_sweep(
    name_or_path: str,
    out: str | None = None,
    steps: int | None = None,
    seeds: int | None = None,
    first_seed: int | None = None,
) -> Sweep:
    """Reads and validates a sweep file into its cells; ConfigError (one line) if it cannot run.

    With `first_seed`, each cell trains seeds first_seed.. (a part of the cell, for
    `python -m pi_jax.merge`), by default in OUT/parts/seeds-<first>-<last>/."""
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
        totals["total_steps"] = steps if steps is not None else steps_per_seed(spec["steps"])
    if seeds is not None or spec.get("seeds") is not None:
        totals["seeds"] = seeds if seeds is not None else spec["seeds"]
    out_dir = pathlib.Path(out if out is not None else spec["out"])
    if first_seed is not None:
        totals["first_seed"] = first_seed
        if out is None:
            last = first_seed + totals.get("seeds", base.seeds) - 1
            out_dir = out_dir / "parts" / f"seeds-{first_seed}-{last}"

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


def select_cells(cells: list[Cell], patterns: list[str] | None) -> list[Cell]:
    """The cells whose name matches one of the shell-style `patterns` ("Hopper-v5-*"), in the
    sweep's order; all of them for None. ConfigError for a pattern that matches none."""
    if patterns is None:
        return cells
    for pattern in patterns:
        if not any(fnmatch.fnmatchcase(cell.name, pattern) for cell in cells):
            raise ConfigError(
                f"--cells {pattern!r} matches none of the sweep's cells: {', '.join(cell.name for cell in cells)}"
            )
    return [cell for cell in cells if any(fnmatch.fnmatchcase(cell.name, pattern) for pattern in patterns)]


def steps_per_seed(value: Any) -> int:
    return step_count(str(value))
