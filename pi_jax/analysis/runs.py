"""The runs a report compares: each run directory's learning curves and Table-1 metrics
(`load_run`), and how a report labels and orders them (`policy_label`, `with_variant_labels`:
"pi", "pi/acktr", "pi[lstm_layers=2]").

A seed's learning curve is its `episode_return` column of metrics.csv against `env_steps`, carried
forward over updates in which no episode finished (so that every seed has a value at every update
once its first episode has ended).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import pathlib
from collections.abc import Sequence
from typing import Any

import numpy as np

from pi_jax import config as config_lib
from pi_jax.config import PAPER_TASKS, POLICIES, Config, ConfigError, as_run, is_brax_task, paper_task
from pi_jax.run.directory import load_run_config, read_metrics

TABLE_POLICIES = ("pi", "scn", "mlp")
"""The paper's Table-1 columns come first; other policies follow."""
METRICS = {"average_reward": "average", "final_reward": "final"}


@dataclasses.dataclass
class RunCurves:
    """One run's learning curves: `returns` [S, U] against `env_steps` [U] (per seed)."""

    run_dir: pathlib.Path
    env: str
    policy: str
    """The policy, and its learner where that is not PPO: "pi", "pi/acktr" (`policy_label`)."""
    seeds: list[int]
    env_steps: np.ndarray
    returns: np.ndarray
    """Carried-forward mean return of finished episodes; NaN before the first one."""
    average_reward: dict[int, float]
    """Mean of each seed's raw curve (updates that finished an episode), as in summary.json."""
    final_reward: dict[int, float]
    """From summary.json (last 10 finished episodes); NaN if the run has no summary."""
    versions: dict[str, str] | None
    """The library versions the run used (summary.json); None if not recorded."""
    notes: list[str]
    config: Config | None = None
    """The run's config.yaml (`with_variant_labels` reads it)."""


def carry_forward(values: np.ndarray) -> np.ndarray:
    """[U] -> [U]: each NaN replaced by the latest finite value before it (NaN if none)."""
    out = np.array(values, dtype=float)
    last = math.nan
    for i, v in enumerate(out):
        if math.isnan(v):
            out[i] = last
        else:
            last = v
    return out


def load_run(run_dir: str | pathlib.Path) -> RunCurves:
    """Reads config.yaml, metrics.csv and (if present) summary.json of a run directory."""
    run_dir = pathlib.Path(run_dir)
    config = load_run_config(run_dir)
    if not (run_dir / "metrics.csv").is_file():
        raise ConfigError(f"{str(run_dir)!r} is not a pi_jax run directory (no metrics.csv)")
    rows = read_metrics(run_dir)
    notes = []
    steps = sorted({int(r["env_steps"]) for r in rows})
    seeds = sorted({int(r["seed"]) for r in rows})
    missing = sorted(set(config.seed_numbers) - set(seeds))
    if missing:
        notes.append(f"{run_dir.name}: no rows for seed(s) {', '.join(map(str, missing))}")
    column = {s: i for i, s in enumerate(steps)}
    raw = np.full((len(seeds), len(steps)), math.nan)
    for r in rows:
        if r["episodes"] > 0:
            raw[seeds.index(int(r["seed"])), column[int(r["env_steps"])]] = r["episode_return"]
    average = {s: float(np.nanmean(raw[i])) if np.isfinite(raw[i]).any() else math.nan for i, s in enumerate(seeds)}
    if not rows or not np.isfinite(raw).any():
        notes.append(f"{run_dir.name}: no training episode has finished yet")
    final = {s: math.nan for s in seeds}
    versions = None
    summary_path = run_dir / "summary.json"
    if summary_path.is_file():
        summary = json.loads(summary_path.read_text())
        per_seed = summary.get("per_seed", {})
        final = {s: _number(per_seed.get(str(s), {}).get("final_reward")) for s in seeds}
        versions = summary.get("versions")
        if versions is None:
            notes.append(f"{run_dir.name}: summary.json records no library versions")
    else:
        notes.append(f"{run_dir.name}: no summary.json (run still going or stopped abruptly); final reward left empty")
    return RunCurves(
        run_dir,
        config.env,
        policy_label(config.policy, config.algorithm),
        seeds,
        np.array(steps, dtype=float),
        np.stack([carry_forward(r) for r in raw]) if len(seeds) else raw,
        average,
        final,
        versions,
        notes,
        config,
    )


def _split_notes(what: str, groups: dict[str, list[str]]) -> list[str]:
    """['runs used different WHAT: A (x, y); B (the other 5)'] where the runs fall in more than one
    group: the runs of every group but the largest named, the largest counted; [] otherwise."""
    if len(groups) < 2:
        return []
    common, *others = sorted(groups, key=lambda g: (-len(groups[g]), g))
    named = "; ".join(f"{g} ({', '.join(groups[g])})" for g in others)
    return [f"runs used different {what}: {named}; {common} (the other {len(groups[common])})"]


def _cell_name(run: RunCurves) -> str:
    return f"{run.run_dir.parent.name}/{run.run_dir.name}"


def version_notes(runs: Sequence[RunCurves]) -> list[str]:
    """One note if the runs that record versions differ in any library's: the runs grouped by the
    versions of the libraries that differ."""
    recorded = [r for r in runs if r.versions]
    packages = list(dict.fromkeys(p for r in recorded for p in r.versions))
    differ = [p for p in packages if len({r.versions.get(p, "not recorded") for r in recorded}) > 1]
    groups: dict[str, list[str]] = {}
    for run in recorded:
        key = ", ".join(f"{p} {run.versions.get(p, 'not recorded')}" for p in differ)
        groups.setdefault(key, []).append(_cell_name(run))
    return _split_notes("library versions", groups)


def physics_notes(runs: Sequence[RunCurves]) -> list[str]:
    """One note where the runs of MuJoCo tasks trained on different physics (C MuJoCo, MJX): the
    same tasks, so the same distributions are expected, but not the same numbers."""
    groups: dict[str, list[str]] = {}
    for run in runs:
        if run.config is not None and run.config.physics is not None:
            groups.setdefault(run.config.physics, []).append(_cell_name(run))
    return _split_notes("physics", groups)


def _number(value: Any) -> float:
    return math.nan if value is None else float(value)


def in_table_order(runs: Sequence[RunCurves]) -> list[RunCurves]:
    """Runs by task (the paper's tasks in its order, each Gymnasium's before brax's, then the
    others as given), then by policy."""
    others = list(dict.fromkeys(r.env for r in runs))

    def task_order(env: str) -> tuple[int, bool, int]:
        paper = paper_task(env)
        if paper in PAPER_TASKS:
            return PAPER_TASKS.index(paper), is_brax_task(env), 0
        return len(PAPER_TASKS), False, others.index(env)

    return sorted(runs, key=lambda r: (*task_order(r.env), policy_order(r.policy)))


def policy_label(policy: str, algorithm: str) -> str:
    """How reports name a run's policy: "pi" for PPO (the paper's main algorithm), "pi/acktr" else.
    `with_variant_labels` may add the config values that set a run apart: "pi[lstm_layers=2]"."""
    return policy if algorithm == "ppo" else f"{policy}/{algorithm}"


def label_parts(label: str) -> tuple[str, str, str]:
    """ "pi/acktr[lstm_layers=2]" -> ("pi", "acktr", "lstm_layers=2"); missing parts are ""."""
    name, _, variant = label.partition("[")
    policy, _, algorithm = name.partition("/")
    return policy, algorithm, variant.rstrip("]")


NOT_A_VARIANT = frozenset(
    {
        "env",
        "policy",
        "algorithm",
        "seeds",
        "first_seed",
        "total_steps",
        "updates_per_chunk",
        "checkpoint_every",
        "keep_checkpoints",
        "physics",
        "physics_threads",
    }
)
"""Config keys that never name a variant: what the label already says, the run's length (a note
of its own), how often it is saved, which do not change what it learns, and what steps the task
(MJX or C MuJoCo: the same task; each run's config.yaml and summary.json say which)."""


def _value_text(value: Any) -> str:
    """A config value as a label shows it: (64, 64) -> "64x64", 3e-4 -> "0.0003"."""
    if isinstance(value, tuple):
        return "x".join(map(str, value))
    return f"{value:g}" if isinstance(value, float) else str(value)


@functools.cache
def _preset(name: str, env: str) -> Config:
    """configs/NAME.yaml as it runs on `env` (`as_run`)."""
    return as_run(config_lib.load(name).replace(env=env))


def _differences(config: Config, reference: Config) -> dict[str, Any]:
    """{key: config's value} where it differs from `reference`, keys of NOT_A_VARIANT aside."""
    return {
        f.name: getattr(config, f.name)
        for f in dataclasses.fields(Config)
        if f.name not in NOT_A_VARIANT and getattr(config, f.name) != getattr(reference, f.name)
    }


def _changed_keys(config: Config) -> dict[str, Any]:
    """{key: value} where the config leaves its learner's own preset (`ALGORITHM_PRESETS`: paper
    for PPO, acktr for ACKTR) on its task (`as_run`: swimmer's default backend is `generalized`),
    on the keys that shape its policy (an `mlp` run's `lstm_layers` changes nothing)."""
    reference = _preset(config_lib.ALGORITHM_PRESETS[config.algorithm], config.env)
    return {k: v for k, v in _differences(config, reference).items() if config_lib.key_shapes(k, config.policy)}


def preset_name(config: Config) -> str | None:
    """The preset (configs/NAME.yaml) of the config's learner that it equals on every key that can
    make a variant (`balanced`, `acktr_cont`), or None."""
    for name in sorted(path.stem for path in config_lib.CONFIG_DIR.glob("*.yaml")):
        try:
            preset = _preset(name, config.env)
        except ConfigError:  # a user's unfinished preset names no run
            continue
        if preset.algorithm == config.algorithm and not _differences(config, preset):
            return name
    return None


def with_variant_labels(runs: Sequence[RunCurves]) -> list[RunCurves]:
    """Runs of one policy label whose configs differ (an ablation: `pi` and `pi` with
    lstm_layers=2) get their own label, column and curve. A run that equals a named preset other
    than its learner's own ("pi[balanced]", "mlp/acktr[acktr_cont]") is named by it wherever any
    run of the same learner in the report, of any policy, leaves that preset's values: a reader
    then tells presets apart by name in every row, not only in the rows of a policy that has both.
    Any other variant is named by the keys where it leaves its learner's preset and the other runs
    of its label do not all agree ("pi[lstm_layers=2]"). A run at its learner's preset keeps the
    plain label, and so does a key every run shares (a whole report under `balanced` reads "pi")."""
    changes = [None if run.config is None else _changed_keys(run.config) for run in runs]
    labelled = []
    for run, changed in zip(runs, changes):
        if not changed:
            labelled.append(run)
            continue
        learner = label_parts(run.policy)[1]
        peers = [
            (other, c) for other, c in zip(runs, changes) if c is not None and label_parts(other.policy)[1] == learner
        ]
        same_learner = [(other.config.policy, c) for other, c in peers]
        same_label = [(other.config.policy, c) for other, c in peers if other.policy == run.policy]
        if not _disagreeing_keys(changed, same_learner):  # nor then with its label, a subset
            labelled.append(run)
            continue
        variant = preset_name(run.config)  # reads the presets: only for runs that need a name
        if variant is None:
            shown = _disagreeing_keys(changed, same_label)
            if not shown:
                labelled.append(run)
                continue
            variant = ",".join(f"{k}={_value_text(changed[k])}" for k in shown)
        labelled.append(dataclasses.replace(run, policy=f"{run.policy}[{variant}]"))
    return labelled


def _disagreeing_keys(changed: dict[str, Any], others: Sequence[tuple[str, dict[str, Any]]]) -> list[str]:
    """The keys of `changed` on which another run, (policy, its changed keys), of a policy the key
    shapes holds another value (or its learner's preset's, where it leaves the key out)."""
    return [
        key
        for key, value in changed.items()
        if any(config_lib.key_shapes(key, policy) and other.get(key) != value for policy, other in others)
    ]


def policy_order(label: str) -> tuple[int, int, str, str]:
    """The paper's Table-1 policies first (pi, scn, mlp), then the others, each with PPO before
    other learners and before its variants: legends and columns agree."""
    policy, algorithm, variant = label_parts(label)
    order = list(dict.fromkeys((*TABLE_POLICIES, *POLICIES)))
    return (order.index(policy) if policy in order else len(order), bool(algorithm), algorithm, variant)
