"""Do Ant-v5's contact forces make its PPO updates fit their own samples? The same run without them:

    python docs/results/probe-2026-12-21-ant-obs/without_contact_forces.py REFERENCE_RUN OUT_DIR [UPDATES]

Trains REFERENCE_RUN's config (one seed of an Ant-v5 cell) for UPDATES updates (default 300) of
its whole schedule, the learning rate annealed as over the whole run, with Ant-v5's observation
cut to its 27 joint positions and velocities, as Gymnasium's `include_cfrc_ext_in_observation=False`
has it (the contact cost stays in the reward). Then prints, over spans of updates, for the
reference (its own metrics.csv) and for this run: the training return, `approx_kl`, `final_kl`,
the mean-shift KL of mean_shift_kl.py and, where logged, `exact_kl`. `final_kl` above the other
two is the update fitting its own sampled actions (docs/stability.md).
"""

import math
import statistics
import sys

import jax.numpy as jnp

from pi_jax.console import quiet  # noqa: F401  (before brax: drops known, harmless messages)

# isort: split
from pi_jax.run.directory import load_run_config, read_metrics
from pi_jax.run.experiment import train
from pi_jax.tasks import gymnasium_v5

# isort: split
from mean_shift_kl import mean_shift_kl  # the sibling probe (this script's directory is on sys.path)

SPANS = ((1, 100), (100, 200), (200, 300))
ACTION_SIZE = 8


def joints_only(self, data):
    """Ant-v5's observation without its 78 contact-force entries: qpos[2:] and qvel, [27]."""
    return jnp.concatenate([data.qpos[2:], data.qvel])


def span_means(rows: list[dict], first: int, last: int) -> dict[str, float]:
    rows = [row for row in rows if first <= row["update"] <= last]
    mean = lambda name: statistics.mean(row[name] for row in rows)  # noqa: E731
    returns = [row["episode_return"] for row in rows if not math.isnan(row["episode_return"])]
    shift = [mean_shift_kl(row, ACTION_SIZE) for row in rows]
    exact = [row.get("exact_kl", math.nan) for row in rows]
    return {
        "return": statistics.mean(returns),
        "approx_kl": mean("approx_kl"),
        "final_kl": mean("final_kl"),
        "mean-shift KL": statistics.mean(shift),
        "exact_kl": statistics.mean(exact),
    }


def report(name: str, rows: list[dict]) -> None:
    for first, last in SPANS:
        values = span_means(rows, first, last)
        shown = ", ".join(f"{key} {value:.3f}" for key, value in values.items())
        print(
            f"{name}, updates {first}-{last}: {shown}; final_kl / mean-shift "
            f"{values['final_kl'] / values['mean-shift KL']:.2f}",
            flush=True,
        )


if __name__ == "__main__":
    reference, out, *rest = sys.argv[1:]
    updates = int(rest[0]) if rest else SPANS[-1][1]
    config = load_run_config(reference)
    gymnasium_v5.Ant.observation = joints_only
    train(config, out, progress=False, stop_after_updates=updates)
    report(f"{reference} (105 observations)", read_metrics(reference))
    report(f"{out} (27 observations, no contact forces)", read_metrics(out))
