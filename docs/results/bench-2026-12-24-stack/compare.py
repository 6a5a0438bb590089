"""How close two runs of one config are, run on two stacks: `python compare.py BEFORE AFTER [--updates N]`.

BEFORE and AFTER are run directories (or their metrics.csv). Prints, over their common updates
(at most N): the largest relative difference of each metric over the seeds at updates 1, 2, 10
and 100, the first update where any metric of any seed differs, and per seed and over the seeds
the mean episode return of the last 100 common updates (those that ended an episode), so that
"the same distribution" is a reading of numbers, not of curves.
"""

import argparse
import math
import pathlib

import numpy as np

from pi_jax.run.directory import read_metrics

SKIP = {"update", "env_steps", "seed", "wall_seconds"}


def read(path: str) -> dict[tuple[int, int], dict[str, float]]:
    """{(update, seed): {metric: value}}, without the metrics a row left empty."""
    path = pathlib.Path(path)
    rows = read_metrics(path if path.is_dir() else path.parent)
    return {
        (int(r["update"]), int(r["seed"])): {k: v for k, v in r.items() if k not in SKIP and not math.isnan(v)}
        for r in rows
    }


def relative_differences(a: dict[str, float], b: dict[str, float]) -> dict[str, float]:
    return {k: abs(a[k] - b[k]) / max(abs(a[k]), abs(b[k]), 1e-30) for k in a if k in b}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("before")
    parser.add_argument("after")
    parser.add_argument("--updates", type=int, default=10**9)
    args = parser.parse_args()
    before, after = read(args.before), read(args.after)
    common = sorted(k for k in before.keys() & after.keys() if k[0] <= args.updates)
    updates = sorted({u for u, _ in common})
    seeds = sorted({s for _, s in common})
    print(f"{len(updates)} common updates (1-{updates[-1]}), seeds {seeds}")
    for update in [u for u in (1, 2, 10, 100) if u in updates]:
        worst = {}
        for seed in seeds:
            for k, d in relative_differences(before[update, seed], after[update, seed]).items():
                worst[k] = max(worst.get(k, 0.0), d)
        print(
            f"update {update}: largest relative difference over seeds "
            + ", ".join(f"{k} {v:.1e}" for k, v in sorted(worst.items()))
        )
    first = next((k for k in common if before[k] != after[k]), None)
    print(f"first (update, seed) with any metric different: {first}")
    last = updates[-100:]
    print(f"mean episode_return over updates {last[0]}-{last[-1]}, per seed:")
    means = {}
    for name, run in (("before", before), ("after", after)):
        per_seed = [
            np.mean([run[u, s]["episode_return"] for u in last if "episode_return" in run[u, s]]) for s in seeds
        ]
        means[name] = per_seed
        print(
            f"  {name}: "
            + ", ".join(f"{m:.1f}" for m in per_seed)
            + f"; mean {np.mean(per_seed):.1f}, std over seeds {np.std(per_seed, ddof=1) if len(seeds) > 1 else 0:.1f}"
        )
    diff = np.mean(means["after"]) - np.mean(means["before"])
    pooled = (
        np.sqrt((np.var(means["before"], ddof=1) + np.var(means["after"], ddof=1)) / len(seeds))
        if len(seeds) > 1
        else 0
    )
    print(f"after - before: {diff:+.1f} (standard error of the difference {pooled:.1f})")


if __name__ == "__main__":
    main()
