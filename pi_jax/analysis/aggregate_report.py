"""Across-task aggregates of a report: normalised scores, IQM and mean with bootstrap CIs, and
the probability that PI improves on each other policy (rliable's protocol, pi_jax.analysis.aggregate).

A seed's score on a task is its final reward (Table 1's "final" column: the mean return of its
last 10 training episodes), normalised so that 0 is an untrained policy's return
(pi_jax/data/random_scores.csv, `python -m pi_jax.random_scores`) and 1 is the best final
reward the paper reports on the task with PPO (pi_jax/data/paper_table1.csv):

    normalised = (score - random) / (paper's best - random)

Only tasks with a random score and a paper value take part, and every policy that takes part
has a run on every task that does, so that the policies are compared on the same tasks. Where
some policy lacks a task (a campaign still training), the aggregate keeps whichever covers more
(policy, task) cells: every policy over the tasks they all have, or the policies that have every
task (the challengers among them) over all the tasks. The notes say what was left out.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from collections.abc import Mapping, Sequence, Set

import numpy as np

from pi_jax.analysis import aggregate
from pi_jax.analysis.markdown import table_lines
from pi_jax.config import paper_task

CONFIDENCE = 0.95
BOOTSTRAP_REPS = 20_000
STATISTICS = {"IQM": aggregate.iqm, "mean": aggregate.mean}


@dataclasses.dataclass
class ScoreMatrices:
    """Normalised scores [R, T] per policy over the same `tasks` (R: seeds, the fewest any cell has)."""

    tasks: list[str]
    scores: dict[str, np.ndarray]
    notes: list[str]


def normalise(score: float, random: float, reference: float) -> float:
    """0 at the random policy's return, 1 at the reference's."""
    return (score - random) / (reference - random)


def paper_best(published: Mapping[tuple[str, str, str], float], task: str) -> float | None:
    """The best final reward of any policy on `task` in the paper's Table 1 (None if absent)."""
    values = [v for (t, metric, _), v in published.items() if t == paper_task(task) and metric == "final_reward"]
    return max(values) if values else None


def scorable_tasks(runs, random: Mapping[str, float], published) -> tuple[list[str], list[str]]:
    """(the tasks of `runs` that can be normalised, in order; notes on those that cannot)."""
    tasks, notes = [], []
    for task in dict.fromkeys(run.env for run in runs):
        reference = paper_best(published, task)
        if task not in random:
            notes.append(f"aggregate: {task} left out (no random-policy score; python -m pi_jax.random_scores)")
        elif reference is None or reference <= random[task]:
            notes.append(f"aggregate: {task} left out (no paper value above the random score to normalise by)")
        else:
            tasks.append(task)
    return tasks, notes


def shared_cells(
    cells: Set[tuple[str, str]], policies: Sequence[str], tasks: Sequence[str], challengers: Sequence[str]
) -> tuple[list[str], list[str], list[str]]:
    """(policies, tasks, notes): every policy over the tasks they all have, or, when that covers
    fewer (policy, task) cells, the policies with every task over all `tasks`, as long as that
    keeps each challenger that has a run. `cells`: the (task, policy) pairs that have a run."""
    shared = [t for t in tasks if all((t, p) in cells for p in policies)]
    complete = [p for p in policies if all((t, p) in cells for t in tasks)]
    keeps_challengers = all(c in complete for c in challengers if any((t, c) in cells for t in tasks))
    if keeps_challengers and len(complete) * len(tasks) > len(policies) * len(shared):
        notes = [
            f"aggregate: {p} left out (no final reward on {', '.join(t for t in tasks if (t, p) not in cells)})"
            for p in policies
            if p not in complete
        ]
        return complete, list(tasks), notes
    notes = [
        f"aggregate: {t} left out (no final reward for {', '.join(p for p in policies if (t, p) not in cells)})"
        for t in tasks
        if t not in shared
    ]
    return list(policies), shared, notes


def score_matrices(
    runs, policies: Sequence[str], random: Mapping[str, float], published, challengers: Sequence[str] = ("pi",)
) -> ScoreMatrices:
    """The normalised final rewards [R, T] of the policies that take part (`shared_cells`), over
    the same tasks."""
    finals = {}
    for run in runs:
        if run.policy in policies:
            finals[(run.env, run.policy)] = [v for v in run.final_reward.values() if not math.isnan(v)]
    scorable, notes = scorable_tasks(runs, random, published)
    with_runs = {cell for cell, values in finals.items() if values}
    policies, tasks, left_out = shared_cells(with_runs, policies, scorable, challengers)
    notes = left_out + notes
    seeds = min((len(finals[(t, p)]) for t in tasks for p in policies), default=0)
    if tasks and any(len(finals[(t, p)]) > seeds for t in tasks for p in policies):
        notes.append(f"aggregate: cells have unequal seed counts; each uses its first {seeds}")
    scores = {
        p: np.array(
            [[normalise(finals[(t, p)][r], random[t], paper_best(published, t)) for t in tasks] for r in range(seeds)]
        ).reshape(seeds, len(tasks))
        for p in policies
    }
    return ScoreMatrices(tasks, scores, notes)


def estimates(
    matrices: ScoreMatrices, reps: int = BOOTSTRAP_REPS, challengers: Sequence[str] = ("pi",)
) -> dict[str, dict]:
    """{"per_policy": {policy: {statistic: (point, low, high)}},
    "improvement": {(challenger, rival): (point, low, high)}}: P(challenger > rival) for each of
    `challengers` that has runs against every other policy (a pair shown one way is not shown again
    the other way)."""
    per_policy = {
        p: {name: aggregate.interval(fn, s, reps=reps, confidence=CONFIDENCE) for name, fn in STATISTICS.items()}
        for p, s in matrices.scores.items()
    }
    pairs = []
    for challenger in (c for c in challengers if c in matrices.scores):
        pairs += [(challenger, r) for r in matrices.scores if r != challenger and (r, challenger) not in pairs]
    improvement = {
        (challenger, rival): aggregate.interval(
            aggregate.probability_of_improvement,
            matrices.scores[challenger],
            matrices.scores[rival],
            reps=reps,
            confidence=CONFIDENCE,
        )
        for challenger, rival in pairs
    }
    return {"per_policy": per_policy, "improvement": improvement}


def _interval_text(estimate: tuple[float, float, float]) -> str:
    point, low, high = estimate
    return f"{point:.2f} [{low:.2f}, {high:.2f}]"


def markdown(matrices: ScoreMatrices, result: dict) -> str:
    """aggregate.md: what the scores are, then the per-policy table and P(challenger > rival)."""
    seeds = next(iter(matrices.scores.values())).shape[0]
    lines = [
        "Normalised final reward: 0 = an untrained policy's return (pi_jax/data/random_scores.csv), "
        "1 = the best final reward the paper reports on the task (Table 1, PPO). "
        f"{len(matrices.tasks)} task{'s' if len(matrices.tasks) != 1 else ''} ({', '.join(matrices.tasks)}), "
        f"{seeds} seeds each; point estimate [{CONFIDENCE:.0%} stratified-bootstrap CI, "
        f"{BOOTSTRAP_REPS:,} replicates].",
        "",
        *table_lines(
            ["policy", *STATISTICS],
            [[p, *(_interval_text(stats[name]) for name in STATISTICS)] for p, stats in result["per_policy"].items()],
        ),
    ]
    if result["improvement"]:
        improvement = [[f"P({c} > {r})", _interval_text(e)] for (c, r), e in result["improvement"].items()]
        lines += ["", *table_lines(["comparison", "probability of improvement"], improvement)]
    return "\n".join(lines) + "\n"


def plot(matrices: ScoreMatrices, result: dict, path: pathlib.Path, colours: Mapping[str, str]) -> None:
    """One panel per statistic (a bar per policy: its CI, a tick at the point) and one of
    P(challenger > rival)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    policies = list(result["per_policy"])
    panels = [*STATISTICS, *(["P(improvement)"] if result["improvement"] else [])]
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels), 0.6 * len(policies) + 1.6), squeeze=False)
    ends = [x for stats in result["per_policy"].values() for (_, low, high) in stats.values() for x in (low, high)]
    margin = 0.05 * (max(ends) - min(ends) or 1.0)
    for ax, name in zip(axes[0], panels):
        if name in STATISTICS:
            ax.set_xlim(min(ends) - margin, max(ends) + margin)  # IQM and mean on one scale
            labels, rows = policies, [result["per_policy"][p][name] for p in policies]
            colour_of = [colours.get(p, "tab:gray") for p in policies]
            ax.set_xlabel("normalised score")
        else:
            labels = [f"{c} > {r}" for c, r in result["improvement"]]
            rows = list(result["improvement"].values())
            colour_of = [colours.get(r, "tab:gray") for _, r in result["improvement"]]
            ax.axvline(0.5, color="black", linestyle="--", linewidth=0.8)
            ax.set_xlim(0, 1)
            ax.set_xlabel("probability")
        for y, ((point, low, high), colour) in enumerate(zip(rows, colour_of)):
            ax.barh(y, high - low, left=low, height=0.6, color=colour, alpha=0.6)
            ax.vlines(point, y - 0.3, y + 0.3, color="black", linewidth=1.5)
        ax.set_yticks(range(len(labels)), labels)
        ax.invert_yaxis()
        ax.set_title(name)
        ax.grid(axis="x", alpha=0.3)
    fig.suptitle(
        f"{len(matrices.tasks)} tasks x {next(iter(matrices.scores.values())).shape[0]} seeds: "
        f"point estimate and {CONFIDENCE:.0%} stratified-bootstrap CI",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_aggregates(
    runs,
    out_dir: pathlib.Path,
    policies: Sequence[str],
    published,
    colours: Mapping[str, str],
    random_scores: Mapping[str, float],
    reps: int = BOOTSTRAP_REPS,
    challengers: Sequence[str] = ("pi",),
) -> tuple[dict | None, list[str]]:
    """Writes aggregate.md and aggregate.png when some policies share some tasks (`shared_cells`);
    returns (the estimates or None, notes). `random_scores`: {task: untrained policy's return}
    (pi_jax.analysis.random_scores.read_random_scores); `challengers`: as in `estimates`."""
    matrices = score_matrices(runs, policies, random_scores, published, challengers)
    if not matrices.scores or not matrices.tasks or not next(iter(matrices.scores.values())).size:
        return None, [*matrices.notes, "aggregate: no task has every policy's final reward; none written"]
    result = estimates(matrices, reps, challengers)
    (out_dir / "aggregate.md").write_text(
        markdown(matrices, result) + "".join(f"\nNote: {n}\n" for n in matrices.notes)
    )
    plot(matrices, result, out_dir / "aggregate.png", colours)
    return {"tasks": matrices.tasks, **result}, matrices.notes
