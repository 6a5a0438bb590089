"""How much of a one-branch policy's KL per update its mean's move explains:

    python docs/results/probe-2026-12-21-ant-obs/mean_shift_kl.py RUN_DIR [RUN_DIR ...]

For a Gaussian policy whose mean moves by d and whose std stays s, KL(old || new) is
A / 2 * (d / s)^2 over A action dimensions. Per update, from a run's metrics.csv row: d its
`action_change_nonlinear` (the RMS change of the mean over the rollout and the dimensions), s
exp(`log_std`) (the std averaged over dimensions in log space); then the mean over updates
WINDOW and every seed, beside the measured `final_kl`. For MLP, whose whole mean is its
nonlinear branch.
"""

import math
import statistics
import sys

from pi_jax.console import quiet  # noqa: F401  (before brax: drops known, harmless messages)

# isort: split
from pi_jax.analysis.update_sizes import WINDOW
from pi_jax.run.directory import load_run_config, read_metrics
from pi_jax.tasks.registry import make_task


def mean_shift_kl(row: dict, action_size: int) -> float:
    return action_size / 2 * (row["action_change_nonlinear"] / math.exp(row["log_std"])) ** 2


def report(run_dir: str) -> None:
    config = load_run_config(run_dir)
    action_size = int(make_task(config.env, config.backend).action_size)
    first, last = WINDOW
    rows = [row for row in read_metrics(run_dir) if first <= row["update"] <= last]
    predicted = statistics.mean(mean_shift_kl(row, action_size) for row in rows)
    measured = statistics.mean(row["final_kl"] for row in rows)
    print(
        f"{run_dir}: A {action_size}, mean-shift KL {predicted:.3f}, "
        f"final_kl {measured:.3f}, ratio {measured / predicted:.2f}"
    )


if __name__ == "__main__":
    for run in sys.argv[1:]:
        report(run)
