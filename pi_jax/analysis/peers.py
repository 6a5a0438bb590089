"""Our runs at 1M env steps beside the PPO numbers that peers publish for the same tasks
(pi_jax/data/peer_ppo_scores.csv: CleanRL's and the RL Zoo's), for `python -m pi_jax.report --paper`.

Peers report PPO after 1M steps; ours train for 2M, so each of our seeds is read at 1M steps:
the mean of its training curve (the carried-forward mean return of finished episodes) over the
updates in the last READ_WINDOW steps up to 1M, then mean ± std over seeds.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from pi_jax.analysis.markdown import table_lines
from pi_jax.analysis.runs import RunCurves, policy_order
from pi_jax.config import DATA_DIR

PEER_SCORES = DATA_DIR / "peer_ppo_scores.csv"
READ_AT = 1_000_000
READ_WINDOW = 50_000
"""Env steps of our curve averaged at READ_AT: about 24 updates of the paper preset."""
SOURCES = {"cleanrl": "CleanRL PPO", "rl-zoo": "RL Zoo PPO"}


@dataclasses.dataclass(frozen=True)
class PeerScore:
    source: str
    task: str
    version: str
    """The task's version the peer ran (ours are v5)."""
    steps: int
    mean: float
    std: float


def peer_scores() -> list[PeerScore]:
    with open(PEER_SCORES, newline="") as f:
        rows = csv.DictReader(line for line in f if not line.startswith("#"))
        return [
            PeerScore(r["source"], r["task"], r["version"], int(r["steps"]), float(r["mean"]), float(r["std"]))
            for r in rows
        ]


def read_at(run: RunCurves, steps: int = READ_AT, window: int = READ_WINDOW) -> list[float]:
    """Each seed's training return at `steps`: the mean of its curve over updates in
    (steps - window, steps]; empty if the run is shorter than `steps` or has no such update."""
    if not len(run.env_steps) or run.env_steps[-1] < steps:
        return []
    inside = (run.env_steps > steps - window) & (run.env_steps <= steps)
    if not inside.any():
        return []
    with np.errstate(all="ignore"):
        values = np.nanmean(np.where(inside, run.returns, np.nan), axis=1)
    return [float(v) for v in values if not math.isnan(v)]


def peers_table(runs: Sequence[RunCurves]) -> str | None:
    """A markdown table of the tasks that peers report: ours at 1M steps per policy, then
    theirs; None if none of `runs` is on such a task or reaches 1M steps."""
    published = peer_scores()
    tasks = [t for t in dict.fromkeys(r.env for r in runs) if any(p.task == t for p in published)]
    ours = {(r.env, r.policy): read_at(r) for r in runs if r.env in tasks}
    ours = {key: values for key, values in ours.items() if values}
    if not ours:
        return None
    policies = sorted(dict.fromkeys(policy for _, policy in ours), key=policy_order)
    sources = list(dict.fromkeys(p.source for p in published))
    rows = []
    for task in dict.fromkeys(env for env, _ in ours):
        row = [task]
        for policy in policies:
            values = ours.get((task, policy), [])
            row.append(f"{np.mean(values):.0f} ± {np.std(values):.0f}" if values else "–")
        for source in sources:
            score = next((p for p in published if p.source == source and p.task == task), None)
            row.append("–" if score is None else f"{score.mean:.0f} ± {score.std:.0f} ({score.version})")
        rows.append(row)
    header = ["task", *(f"{p} at 1M" for p in policies), *(SOURCES.get(s, s) for s in sources)]
    return (
        "\n".join(table_lines(header, rows))
        + "\n\nOurs: the training return at 1M env steps (mean over the last 50k steps before it, then "
        "mean ± std over seeds), PPO as each run's config.yaml sets it. Peers: PPO after 1M steps on the task's "
        "earlier version (in parentheses) in C MuJoCo; CleanRL's over seeds with its defaults, the RL "
        "Zoo's over the episodes of one agent with tuned settings, its policy deterministic "
        "(pi_jax/data/peer_ppo_scores.csv).\n"
    )
