"""Learning curves and a Table-1 report from run directories.

    python -m pi_jax.report RUN_DIR [RUN_DIR ...] [--out DIR] [--paper] [--smooth STEPS] [--band std|iqm]
                            [--readme FILE]

writes DIR/learning_curves.png (one panel per env, one colour per policy: each seed's
curve smoothed, then the mean over seeds as a line and +- one standard deviation over
seeds as a band, or with `--band iqm` the IQM over seeds and its 95% bootstrap CI),
DIR/table1.md and DIR/table1.csv (rows: tasks; columns: average and final reward
per policy, mean +- std over seeds), DIR/aggregate.md and DIR/aggregate.png (normalised
scores across tasks: IQM, mean and P(PI > rival) with stratified-bootstrap CIs;
pi_jax.analysis.aggregate_report), DIR/evaluation.md where runs have an eval.json (each run's
evaluation, branch by branch; pi_jax.analysis.evaluation_report), and prints the tables and any notes.
`--paper` adds the paper's Table-1 value after each of ours (pi_jax/data/paper_table1.csv:
a column of its own in the CSV, in parentheses in the markdown)
and counts, metric by metric, the tasks on which PI beats SCN and MLP in both.
In the markdown table, PI's value is in bold where it beats every other policy shown.
Runs of one policy whose configs differ (an ablation) are labelled by the keys they change,
"pi[lstm_layers=2]" (`with_variant_labels`).
`--readme FILE` copies the new table1.md and aggregate.md into FILE's generated blocks
(pi_jax.analysis.generated_blocks), so that a document's results are always the report's.

A seed's learning curve is its `episode_return` column of metrics.csv against
`env_steps`, carried forward over updates in which no episode finished (so that
every seed has a value at every update once its first episode has ended).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import pathlib
import sys
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from pi_jax.analysis import aggregate, generated_blocks
from pi_jax.analysis.aggregate_report import write_aggregates
from pi_jax.analysis.evaluation_report import write_evaluation
from pi_jax.analysis.markdown import table_lines
from pi_jax.config import PAPER_TASKS, POLICIES, Config, ConfigError, as_run, step_count
from pi_jax.errors import UserError, exit_with_error
from pi_jax.random_scores import RANDOM_SCORES
from pi_jax.run.directory import load_run_config, read_metrics

POLICY_COLOURS = {
    "pi": "tab:red",
    "scn": "tab:blue",
    "mlp": "tab:green",
    "linear": "tab:purple",
    "nonlinear": "tab:orange",
    "lstm": "tab:brown",
}
TABLE_POLICIES = ("pi", "scn", "mlp")
"""The paper's Table-1 columns come first; other policies follow."""
METRICS = {"average_reward": "average", "final_reward": "final"}
PAPER_TABLE = pathlib.Path(__file__).resolve().parent / "data" / "paper_table1.csv"


def paper_table() -> dict[tuple[str, str, str], float]:
    """The paper's Table 1 as {(task, metric, policy): value}, metric "average_reward" or "final_reward"."""
    names = {short: metric for metric, short in METRICS.items()}
    with open(PAPER_TABLE, newline="") as f:
        rows = csv.DictReader(line for line in f if not line.startswith("#"))
        return {
            (row["task"], names[row["metric"]], policy): float(row[policy]) for row in rows for policy in TABLE_POLICIES
        }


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
    missing = sorted(set(range(1, config.seeds + 1)) - set(seeds))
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


def version_notes(runs: Sequence[RunCurves]) -> list[str]:
    """One note per library whose version differs between the runs that record versions."""
    recorded = [r for r in runs if r.versions]
    notes = []
    for package in dict.fromkeys(p for r in recorded for p in r.versions):
        used = {}
        for run in recorded:
            used.setdefault(run.versions.get(package, "not recorded"), []).append(run.run_dir.name)
        if len(used) > 1:
            notes.append(
                f"runs used different {package} versions: "
                + "; ".join(f"{version} ({', '.join(names)})" for version, names in sorted(used.items()))
            )
    return notes


def _number(value: Any) -> float:
    return math.nan if value is None else float(value)


def mean_and_std(values: Sequence[float]) -> tuple[float, float, int]:
    """Mean and (population) std of the finite values, and how many there were."""
    finite = np.array([v for v in values if not math.isnan(v)])
    if finite.size == 0:
        return math.nan, math.nan, 0
    return float(finite.mean()), float(finite.std()), int(finite.size)


@dataclasses.dataclass
class Table:
    """The Table-1 layout: task, then average and final reward per policy (and the paper's)."""

    header: list[str]
    rows: list[list[str]]
    bold: set[tuple[int, int]]
    """(row, column) of the cells where PI beats every other policy of the table."""
    notes: list[str]


def seed_stats(runs: Sequence[RunCurves]) -> dict[tuple[str, str, str], tuple[float, float, int, int]]:
    """{(env, metric, policy): (mean, std, seeds with a value, seeds)} over each run's seeds."""
    return {
        (run.env, metric, run.policy): (*mean_and_std(list(getattr(run, metric).values())), len(run.seeds))
        for run in runs
        for metric in METRICS
    }


def table_rows(runs: Sequence[RunCurves], paper: bool = False) -> Table:
    """Mean +- std over seeds of each run's average and final reward, one row per task."""
    policies = sorted(dict.fromkeys(r.policy for r in runs), key=_policy_order)
    stats = seed_stats(runs)
    published = paper_table() if paper else {}
    header, columns = ["task"], []
    for metric, short in METRICS.items():
        for p in policies:
            columns.append(("ours", metric, p))
            header.append(f"{short}: {p}")
            if paper and p in TABLE_POLICIES:  # the paper's value right after ours
                columns.append(("paper", metric, p))
                header.append(f"{short}: {p} (paper)")
    rows, bold = [], set()
    for i, env in enumerate(dict.fromkeys(r.env for r in runs)):
        row = [env]
        for source, metric, policy in columns:
            if source == "paper":
                value = published.get((env, metric, policy))
                row.append("" if value is None else f"{value:g}")
                continue
            mean, std, n, seeds = stats.get((env, metric, policy), (math.nan, math.nan, 0, 0))
            row.append("" if n == 0 else f"{mean:.1f} ± {std:.1f}" + ("" if n == seeds else f" ({n} seeds)"))
            if (
                policy == "pi"
                and n
                and beats_all(stats, env, metric, [p for p in policies if p != "pi" and "/" not in p])
            ):
                bold.add((i, len(row) - 1))
        rows.append(row)
    notes = claim_notes(stats, published, [r.env for r in runs]) if "pi" in policies else []
    return Table(header, rows, bold, notes)


def _mean(stats, env: str, metric: str, policy: str) -> float:
    mean, _, n, _ = stats.get((env, metric, policy), (math.nan, math.nan, 0, 0))
    return mean if n else math.nan


def beats_all(stats, env: str, metric: str, others: Sequence[str]) -> bool:
    """PI's mean above every other policy's that has a value (and there is at least one)."""
    rivals = [_mean(stats, env, metric, p) for p in others]
    rivals = [r for r in rivals if not math.isnan(r)]
    return bool(rivals) and all(_mean(stats, env, metric, "pi") > r for r in rivals)


def mean_gain(pairs: Sequence[tuple[float, float]]) -> float:
    """The mean over tasks of PI's relative gain on a rival, (pi - rival) / |rival|, from
    (pi, rival) pairs; the sign is right for negative rewards too (reacher)."""
    return sum((pi - rival) / abs(rival) for pi, rival in pairs) / len(pairs)


def claim_notes(stats, published, envs: Sequence[str]) -> list[str]:
    """Per metric and rival: the tasks where PI's mean is higher and PI's mean relative gain
    (`mean_gain`), ours against the paper's over the same tasks."""
    notes = []
    for metric, short in METRICS.items():
        parts = []
        for rival in ("scn", "mlp"):
            tasks = [
                e
                for e in dict.fromkeys(envs)
                if not math.isnan(_mean(stats, e, metric, "pi")) and not math.isnan(_mean(stats, e, metric, rival))
            ]
            if not tasks:
                continue
            ours = [(_mean(stats, e, metric, "pi"), _mean(stats, e, metric, rival)) for e in tasks]
            won = sum(pi > other for pi, other in ours)
            part = f"PI > {rival.upper()} on {won} of {len(ours)} tasks, mean gain {mean_gain(ours):+.0%}"
            theirs = [
                (published[(e, metric, "pi")], published[(e, metric, rival)])
                for e in tasks
                if (e, metric, rival) in published and (e, metric, "pi") in published
            ]
            if theirs:
                won = sum(pi > other for pi, other in theirs)
                part += f" (the paper: {won} of {len(theirs)}, {mean_gain(theirs):+.0%})"
            parts.append(part)
        if parts:
            notes.append(f"{short} reward: " + "; ".join(parts))
    return notes


def markdown_table(table: Table) -> str:
    """The table for reading: each "(paper)" column folded into the cell before it, as
    "ours (paper's)", so that three policies and two metrics make seven columns, not 13."""
    header = table.header
    shown = [j for j, name in enumerate(header) if not name.endswith(" (paper)")]
    paper_column = {j: j + 1 for j in shown if j + 1 < len(header) and header[j + 1].endswith(" (paper)")}

    def cell(i: int, j: int) -> str:
        ours = table.rows[i][j]
        text = f"**{ours}**" if (i, j) in table.bold else (ours or "–")
        paper = table.rows[i][paper_column[j]] if j in paper_column else ""
        return text + (f" ({paper})" if paper else "")

    lines = table_lines([header[j] for j in shown], [[cell(i, j) for j in shown] for i in range(len(table.rows))])
    return "\n".join(lines) + "\n" + ("\nIn parentheses: the paper's value (Table 1).\n" if paper_column else "")


def smoothed(env_steps: np.ndarray, values: np.ndarray, window: float) -> np.ndarray:
    """[U] -> [U]: each point the mean of the finite values within +-window/2 env steps of it
    (NaN where there are none); `window` 0 returns `values` as they are."""
    values = np.asarray(values, dtype=float)
    if window <= 0 or values.size == 0:
        return values.copy()
    finite = np.isfinite(values)
    sums = np.concatenate([[0.0], np.cumsum(np.where(finite, values, 0.0))])
    counts = np.concatenate([[0], np.cumsum(finite)])
    low = np.searchsorted(env_steps, env_steps - window / 2, side="left")
    high = np.searchsorted(env_steps, env_steps + window / 2, side="right")
    n = counts[high] - counts[low]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, (sums[high] - sums[low]) / n, np.nan)


def default_window(runs: Sequence[RunCurves]) -> float:
    """The smoothing window when none is given: 1/40 of the longest run, in env steps, to two
    significant digits (50k for a 2M-step run)."""
    longest = max((float(r.env_steps[-1]) for r in runs if len(r.env_steps)), default=0.0)
    return float(f"{longest / 40:.2g}")


def _mean_and_std(curves: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std over seeds [S, U] -> [U], ignoring seeds without a value yet."""
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # nanmean/nanstd of all-NaN columns, masked below
        counts = np.isfinite(curves).sum(0)
        return (np.where(counts > 0, np.nanmean(curves, 0), np.nan), np.where(counts > 0, np.nanstd(curves, 0), np.nan))


BANDS = ("std", "iqm")
"""What a curve shows: the mean over seeds with a +-1 std band, or the IQM over seeds with its
95% bootstrap CI (rliable's sample-efficiency curves)."""


def plot_learning_curves(
    runs: Sequence[RunCurves], path: pathlib.Path, window: float | None = None, band: str = "std"
) -> float:
    """One panel per env; per run each seed's curve smoothed over `window` env steps (default
    `default_window`), then the mean over seeds and a +-1 std band (`band` "std") or the IQM
    over seeds and its 95% bootstrap CI ("iqm"), and the raw mean faint behind. Returns the window used."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    window = default_window(runs) if window is None else window
    envs = list(dict.fromkeys(r.env for r in runs))
    colour_of = colours([r.policy for r in runs])
    fig, axes = plt.subplots(1, len(envs), figsize=(5.5 * len(envs), 4), squeeze=False)
    for ax, env in zip(axes[0], envs):
        for run in sorted((r for r in runs if r.env == env), key=lambda r: _policy_order(r.policy)):
            colour = colour_of[run.policy]
            style = "--" if label_parts(run.policy)[1] else "-"
            label = f"{run.policy} ({len(run.seeds)} seed{'s' if len(run.seeds) != 1 else ''})"
            if window > 0:
                raw_mean, _ = _mean_and_std(run.returns)
                ax.plot(run.env_steps, raw_mean, color=colour, linewidth=0.6, alpha=0.25)
            curves = (
                np.stack([smoothed(run.env_steps, seed, window) for seed in run.returns])
                if len(run.seeds)
                else run.returns
            )
            if band == "iqm":
                line, low, high = aggregate.iqm_curve(curves)
            else:
                line, std = _mean_and_std(curves)
                low, high = line - std, line + std
            ax.plot(run.env_steps, line, color=colour, label=label, linewidth=1.8, linestyle=style)
            ax.fill_between(run.env_steps, low, high, color=colour, alpha=0.2, linewidth=0)
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(_steps_label))
        ax.set_title(env)
        ax.set_xlabel("env steps per seed")
        ax.set_ylabel("episode return (training)")
        ax.grid(alpha=0.3)
        ax.legend(loc="best")
    smoothing = f"\neach seed smoothed over {_steps_label(window)} env steps (raw mean faint)" if window > 0 else ""
    shown = "IQM over seeds, band its 95% bootstrap CI" if band == "iqm" else "mean over seeds, band ±1 std over seeds"
    fig.suptitle(f"Learning curves: {shown}{smoothing}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return window


def in_table_order(runs: Sequence[RunCurves]) -> list[RunCurves]:
    """Runs by task (the paper's tasks in its order, then the others as given), then by policy."""
    tasks = list(dict.fromkeys((*PAPER_TASKS, *(r.env for r in runs))))
    return sorted(runs, key=lambda r: (tasks.index(r.env), _policy_order(r.policy)))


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
    {"env", "policy", "algorithm", "seeds", "total_steps", "updates_per_chunk", "checkpoint_every", "keep_checkpoints"}
)
"""Config keys that never name a variant: what the label already says, the run's length (a note
of its own) and how often it is saved, which do not change what it learns."""


def _value_text(value: Any) -> str:
    """A config value as a label shows it: (64, 64) -> "64x64", 3e-4 -> "0.0003"."""
    if isinstance(value, tuple):
        return "x".join(map(str, value))
    return f"{value:g}" if isinstance(value, float) else str(value)


def _changed_keys(config: Config) -> dict[str, Any]:
    """{key: value} where the config leaves its task's defaults (`as_run`: swimmer's default
    backend is `generalized`), keys of NOT_A_VARIANT aside."""
    defaults = as_run(Config().replace(env=config.env))
    return {
        f.name: getattr(config, f.name)
        for f in dataclasses.fields(Config)
        if f.name not in NOT_A_VARIANT and getattr(config, f.name) != getattr(defaults, f.name)
    }


def with_variant_labels(runs: Sequence[RunCurves]) -> list[RunCurves]:
    """Runs of one policy label whose configs differ (an ablation: `pi` and `pi` with
    lstm_layers=2) get the keys where they leave their task's defaults and the other runs of
    the label do not all agree, "pi[lstm_layers=2]", so that each has its own column and curve;
    a run at the defaults keeps the plain label, and so does a key every run of the label shares
    (ACKTR's learning rate)."""
    changes = [None if run.config is None else _changed_keys(run.config) for run in runs]
    labelled = []
    for run, changed in zip(runs, changes):
        group = [c for other, c in zip(runs, changes) if other.policy == run.policy and c is not None]
        shown = [k for k, v in (changed or {}).items() if any(c.get(k) != v for c in group)]
        variant = ",".join(f"{k}={_value_text(changed[k])}" for k in shown)
        labelled.append(dataclasses.replace(run, policy=f"{run.policy}[{variant}]") if variant else run)
    return labelled


VARIANT_COLOURS = ("tab:pink", "tab:olive", "tab:cyan", "tab:gray")


def colours(labels: Sequence[str]) -> dict[str, str]:
    """A colour per label: the policy's (POLICY_COLOURS; its ACKTR run shares it, dashed), and
    for each variant the next of VARIANT_COLOURS."""
    variants = [label for label in dict.fromkeys(labels) if label_parts(label)[2]]
    return {
        label: (
            VARIANT_COLOURS[variants.index(label) % len(VARIANT_COLOURS)]
            if label in variants
            else POLICY_COLOURS.get(label_parts(label)[0], "black")
        )
        for label in labels
    }


def _policy_order(label: str) -> tuple[int, int, str, str]:
    """The paper's Table-1 policies first (pi, scn, mlp), then the others, each with PPO before
    other learners and before its variants: legends and columns agree."""
    policy, algorithm, variant = label_parts(label)
    order = list(dict.fromkeys((*TABLE_POLICIES, *POLICIES)))
    return (order.index(policy) if policy in order else len(order), bool(algorithm), algorithm, variant)


def _steps_label(x: float, _position=None) -> str:
    """200000 -> "200k", 2000000 -> "2M"."""
    for scale, suffix in ((1e6, "M"), (1e3, "k")):
        if abs(x) >= scale:
            return f"{x / scale:g}{suffix}"
    return f"{x:g}"


def write_report(
    run_dirs: Sequence[str | pathlib.Path],
    out_dir: str | pathlib.Path,
    paper: bool = False,
    smooth: float | None = None,
    band: str = "std",
    random_scores: str | pathlib.Path = RANDOM_SCORES,
) -> dict[str, Any]:
    """Writes learning_curves.png, table1.md, table1.csv and (where the runs allow, see
    pi_jax.analysis.aggregate_report) aggregate.md and aggregate.png, and evaluation.md (where a run has
    an eval.json) to `out_dir`; returns paths, table,
    aggregates and notes (`claims`: PI against SCN and MLP, task by task, beside the paper's
    with `paper`). `smooth`: the curves' smoothing window in env steps (None: `default_window`;
    0: raw); `band`: one of BANDS; `random_scores`: the CSV of untrained-policy returns."""
    runs = in_table_order(with_variant_labels([load_run(d) for d in run_dirs]))
    notes = [n for r in runs for n in r.notes] + version_notes(runs)
    for env in dict.fromkeys(r.env for r in runs):
        lengths = {int(r.env_steps[-1]) if len(r.env_steps) else 0 for r in runs if r.env == env}
        if len(lengths) > 1:
            notes.append(
                f"{env}: runs of unequal length ({', '.join(map(str, sorted(lengths)))} steps per seed); "
                "each curve ends where its run does, and average rewards cover different spans"
            )
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    table = table_rows(runs, paper)
    (out_dir / "table1.md").write_text(
        markdown_table(table)
        + "".join(f"\n{claim}\n" for claim in table.notes)
        + "".join(f"\nNote: {n}\n" for n in notes)
    )
    with open(out_dir / "table1.csv", "w", newline="") as f:
        csv.writer(f).writerows([table.header, *table.rows])
    window = plot_learning_curves(runs, out_dir / "learning_curves.png", smooth, band)
    policies = sorted(dict.fromkeys(r.policy for r in runs), key=_policy_order)
    aggregates, aggregate_notes = write_aggregates(
        runs, out_dir, policies, paper_table(), colours(policies), random_scores
    )
    notes += aggregate_notes
    return {
        "aggregates": aggregates,
        "evaluation": write_evaluation(runs, out_dir),
        "smoothing_window": window,
        "png": out_dir / "learning_curves.png",
        "markdown": out_dir / "table1.md",
        "csv": out_dir / "table1.csv",
        "header": table.header,
        "rows": table.rows,
        "bold": table.bold,
        "table": table,
        "claims": table.notes,
        "notes": notes,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pi_jax.report", description=__doc__.splitlines()[0])
    parser.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    parser.add_argument("--out", default="report", help="output folder (default: ./report)")
    parser.add_argument("--paper", action="store_true", help="add the paper's Table-1 values beside ours")
    parser.add_argument(
        "--readme",
        metavar="FILE",
        help="also copy the new tables into FILE's '<!-- generated from OUT/... -->' blocks",
    )
    parser.add_argument(
        "--smooth",
        metavar="STEPS",
        help="smooth each seed's curve over this many env steps, e.g. 50000 or 5e4 (default: 1/40 of the "
        "longest run; 0: raw curves)",
    )
    parser.add_argument(
        "--band",
        choices=BANDS,
        default="std",
        help="curves: mean with a +-1 std band over seeds (default), or IQM with its 95%% bootstrap CI",
    )
    args = parser.parse_args(argv)
    try:
        smooth = None if args.smooth is None else float(step_count(args.smooth, "--smooth"))
        if smooth is not None and smooth < 0:
            raise ConfigError(f"--smooth must be 0 or more env steps, got {args.smooth!r}")
        if args.readme and not pathlib.Path(args.readme).is_file():
            raise UserError(f"--readme: no such file: {args.readme}")
        result = write_report(args.run_dirs, args.out, paper=args.paper, smooth=smooth, band=args.band)
        tables = {result["markdown"]} | ({pathlib.Path(args.out) / "aggregate.md"} if result["aggregates"] else set())
        tables |= {result["evaluation"]} if result["evaluation"] else set()
        refreshed = generated_blocks.refresh(args.readme, tables) if args.readme else []
    except UserError as error:
        exit_with_error(parser, error)
    print(markdown_table(result["table"]), end="")
    for claim in result["claims"]:
        print(claim)
    for note in result["notes"]:
        print(f"note: {note}")
    written = [result["png"], result["markdown"], result["csv"]]
    if result["aggregates"]:
        print((pathlib.Path(args.out) / "aggregate.md").read_text().split("\nNote: ")[0], end="")
        written += [pathlib.Path(args.out) / name for name in ("aggregate.md", "aggregate.png")]
    if result["evaluation"]:
        written.append(result["evaluation"])
    print("written: " + ", ".join(map(str, written)))
    if refreshed:
        print(f"refreshed in {args.readme}: " + ", ".join(refreshed))
    return 0


if __name__ == "__main__":
    sys.exit(main())
