"""One run directory from runs that trained other seeds of the same config (`first_seed`).

A cell too long for one sitting is trained as parts, say seeds 1-2, 3-4 and 5, each an ordinary
run directory (`train.py --first-seed 3 --seeds 2`), and `merge_runs` joins them into the run
directory a 5-seed run would have written: config.yaml with all the seeds, metrics.csv with every
part's rows in (update, seed) order, summary.json and eval.json with the per-seed entries of every
part and their means recomputed, and the parts' TensorBoard folders. Seed s starts from PRNGKey(s)
whichever seeds it is trained with, so a part's seeds are the 5-seed run's seeds to float rounding
(the seeds of one program are vmapped, which rounds differently from a program of other width).

The merged directory holds no checkpoints: its summary lists its parts (paths relative to it), and
`pi_jax.evaluation.policy.load_seeds` loads their checkpoints, so evaluating, rendering and
`load_policy` work on it while the parts are there.
"""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import shutil
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from pi_jax.config import Config, ConfigError
from pi_jax.run.directory import CSV_HEADER, load_run_config, metric_lines, read_summary, write_config, write_json
from pi_jax.run.metrics import over_seeds, table_metrics

SEED_KEYS = ("seeds", "first_seed")
"""The config keys in which the parts may differ."""
SHARED_SUMMARY_KEYS = ("env", "policy", "algorithm", "backend", "updates", "env_steps_per_seed", "param_counts")
"""Summary entries every part must agree on."""
PART_SUMMARY_KEYS = (
    "lstm_loops",
    "lstm_loops_reason",
    "wall_seconds",
    "compile_seconds",
    "env_steps_per_second",
    "segments",
    "peak_memory_mb",
    "versions",
    "stalls",
)
"""Summary entries kept per part (where each part ran is its own)."""
SHARED_EVAL_KEYS = ("env", "policy", "checkpoint_update", "env_steps_per_seed", "episodes_per_seed", "deterministic")


@dataclasses.dataclass(frozen=True)
class Part:
    """One run directory to merge: its config, summary and eval.json (None if not evaluated)."""

    run_dir: pathlib.Path
    config: Config
    summary: dict[str, Any]
    evaluation: dict[str, Any] | None

    @classmethod
    def read(cls, run_dir: str | pathlib.Path) -> Part:
        run_dir = pathlib.Path(run_dir)
        config = load_run_config(run_dir)
        summary = read_summary(run_dir)
        if summary is None or summary.get("status") != "completed":
            state = "no summary.json" if summary is None else f"status {summary.get('status')!r}"
            raise ConfigError(f"cannot merge {str(run_dir)!r}: only completed runs merge ({state})")
        eval_path = run_dir / "eval.json"
        evaluation = json.loads(eval_path.read_text()) if eval_path.is_file() else None
        return cls(run_dir, config, summary, evaluation)


def merged_config(parts: Sequence[Part]) -> Config:
    """The parts' shared config, with all their seeds; ConfigError where they differ or where
    their seeds overlap or leave a gap."""
    first = parts[0]
    shared = {k: v for k, v in first.config.to_dict().items() if k not in SEED_KEYS}
    for part in parts[1:]:
        other = {k: v for k, v in part.config.to_dict().items() if k not in SEED_KEYS}
        key = next((k for k in shared if shared[k] != other.get(k)), None)
        if key is not None:
            raise ConfigError(
                f"cannot merge {str(part.run_dir)!r} with {str(first.run_dir)!r}: "
                f"{key} is {other.get(key)!r} there and {shared[key]!r} here"
            )
    numbers = sorted(seed for part in parts for seed in part.config.seed_numbers)
    repeated = sorted({s for s in numbers if numbers.count(s) > 1})
    if repeated:
        raise ConfigError(f"cannot merge: more than one part trained seed(s) {', '.join(map(str, repeated))}")
    missing = sorted(set(range(numbers[0], numbers[-1] + 1)) - set(numbers))
    if missing:
        raise ConfigError(f"cannot merge: no part trained seed(s) {', '.join(map(str, missing))}")
    return first.config.replace(seeds=len(numbers), first_seed=numbers[0])


def _agreed(parts: Sequence[Part], what: str, value_of: Callable[[Part], Any]) -> Any:
    """value_of(part), which every part must share; ConfigError naming `what` otherwise."""
    value = value_of(parts[0])
    for part in parts[1:]:
        if value_of(part) != value:
            raise ConfigError(
                f"cannot merge {str(part.run_dir)!r} with {str(parts[0].run_dir)!r}: "
                f"their {what} differ ({value_of(part)!r} against {value!r})"
            )
    return value


def _agreed_keys(parts: Sequence[Part], file: str, keys: Sequence[str]) -> dict[str, Any]:
    """{key: value} of `keys` in each part's `file` ("summary" or "evaluation"), which all must share."""
    return {key: _agreed(parts, f"{file}'s {key!r}", lambda p, k=key: getattr(p, file).get(k)) for key in keys}


def merged_summary(parts: Sequence[Part], config: Config, out: pathlib.Path) -> dict[str, Any]:
    """summary.json of the merged run: the shared entries, the Table-1 metrics of all seeds,
    totals of the parts' time, and each part's own record under "parts"."""
    shared = _agreed_keys(parts, "summary", (*SHARED_SUMMARY_KEYS, "versions"))  # one set of library versions
    per_seed = {seed: entry for p in parts for seed, entry in p.summary["per_seed"].items()}
    seeds = config.seed_numbers
    average = np.array([_number(per_seed[str(s)]["average_reward"]) for s in seeds])
    final = np.array([_number(per_seed[str(s)]["final_reward"]) for s in seeds])
    steps = sum(p.summary["updates"] * config.steps_per_update * p.config.seeds for p in parts)
    return {
        "status": "completed",
        **shared,
        "seeds": seeds,
        "wall_seconds": sum(p.summary["wall_seconds"] for p in parts),
        "compile_seconds": sum(p.summary["compile_seconds"] for p in parts),
        "env_steps_per_second": steps / sum(_run_seconds(p) for p in parts),
        "peak_memory_mb": max(p.summary["peak_memory_mb"] for p in parts),
        "latest_checkpoint": None,
        "parts": [
            {
                "run_dir": os.path.relpath(p.run_dir.resolve(), out.resolve()),
                "seeds": p.config.seed_numbers,
                **{k: p.summary[k] for k in PART_SUMMARY_KEYS if k in p.summary},
            }
            for p in parts
        ],
        **table_metrics(seeds, average, final),
    }


def _run_seconds(part: Part) -> float:
    """Seconds the part's compiled chunks ran (compile excluded), over all its segments (a resumed
    run has one per process, each with its own rate; a summary without segments is one)."""
    summary = part.summary
    whole = {
        "first_update": 1,
        "last_update": summary["updates"],
        "env_steps_per_second": summary["env_steps_per_second"],
    }
    per_update = part.config.steps_per_update * part.config.seeds
    return sum(
        (segment["last_update"] - segment["first_update"] + 1) * per_update / segment["env_steps_per_second"]
        for segment in summary.get("segments", [whole])
    )


def _number(value: float | None) -> float:
    """A summary's number (null in JSON where it was NaN)."""
    return float("nan") if value is None else float(value)


def _seed_entries(entries: Sequence[dict[str, Any]], seeds: Sequence[int]) -> dict[str, Any]:
    """The parts' per-seed entries of one evaluation, in seed order."""
    return {str(s): e["per_seed"][str(s)] for s in seeds for e in entries if str(s) in e["per_seed"]}


def merged_evaluation(parts: Sequence[Part], config: Config) -> dict[str, Any] | None:
    """eval.json of the merged run (None if no part was evaluated); ConfigError if only some
    parts were, or if they were evaluated differently."""
    evaluated = [p for p in parts if p.evaluation is not None]
    if not evaluated:
        return None
    if len(evaluated) < len(parts):
        missing = next(p for p in parts if p.evaluation is None)
        raise ConfigError(f"cannot merge: {str(missing.run_dir)!r} has no eval.json where other parts have one")
    shared = _agreed_keys(parts, "evaluation", SHARED_EVAL_KEYS)
    branches = _agreed(parts, "evaluated branches", lambda p: sorted(p.evaluation["branches"]))
    task = _agreed(parts, "Gymnasium evaluations", lambda p: (p.evaluation.get("gymnasium") or {}).get("task"))
    seeds = config.seed_numbers
    out = {
        **shared,
        "seeds": seeds,
        "branches": {
            name: over_seeds(_seed_entries([p.evaluation["branches"][name] for p in parts], seeds), np.float32)
            for name in branches
        },
    }
    if task is not None:
        gymnasium = _seed_entries([p.evaluation["gymnasium"] for p in parts], seeds)
        out["gymnasium"] = {"task": task, **over_seeds(gymnasium, np.float64)}
    return out


def merge_runs(part_dirs: Sequence[str | pathlib.Path], out: str | pathlib.Path) -> dict[str, Any]:
    """Writes the run directory `out` joining the completed runs `part_dirs` (other seeds of one
    config); returns its summary. Everything is checked before anything is written, and `out`
    appears whole (built beside it, then renamed); an existing `out` is refused."""
    out = pathlib.Path(out)
    if not part_dirs:
        raise ConfigError("merge needs at least one run directory")
    if out.exists():
        raise ConfigError(f"{str(out)!r} exists; merge writes a new run directory")
    parts = sorted((Part.read(d) for d in part_dirs), key=lambda p: p.config.first_seed)
    config = merged_config(parts)
    summary = merged_summary(parts, config, out)
    evaluation = merged_evaluation(parts, config)
    rows = sorted(
        (line for p in parts for line in metric_lines(p.run_dir / "metrics.csv")),
        key=lambda line: tuple(int(v) for v in line.split(",", 3)[0:3:2]),  # (update, seed)
    )

    building = out.with_name(f".{out.name}.merging")
    shutil.rmtree(building, ignore_errors=True)  # a merge that stopped half-way
    building.mkdir(parents=True)
    write_config(building, config)
    (building / "metrics.csv").write_text(CSV_HEADER + "".join(rows))
    for part in parts:
        for board in sorted((part.run_dir / "tensorboard").glob("seed_*")):
            shutil.copytree(board, building / "tensorboard" / board.name)
    write_json(building / "summary.json", summary)
    if evaluation is not None:
        write_json(building / "eval.json", evaluation)
    os.replace(building, out)
    return summary


def part_dirs(run_dir: str | pathlib.Path) -> list[pathlib.Path] | None:
    """The parts of a merged run directory (from its summary), or None for an ordinary run."""
    run_dir = pathlib.Path(run_dir)
    parts = (read_summary(run_dir) or {}).get("parts")
    return None if parts is None else [run_dir / entry["run_dir"] for entry in parts]
