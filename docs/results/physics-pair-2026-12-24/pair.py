"""The same cell on both physics: Hopper-v5 pi, paper preset, 5 seeds x 2M env steps, trained on
MJX (results/gym/Hopper-v5-pi) and on C MuJoCo (results/physics/Hopper-v5-pi).

Writes curves.png (both runs' learning curves in one panel, each seed smoothed, mean +-1 std) and
prints, per run, each seed's average and final reward (Table 1's metrics, summary.json) with
their mean and standard deviation over the seeds, and the difference of the means in units of
its standard error: the two physics give the same distribution if that is small.
  python docs/results/physics-pair-2026-12-24/pair.py > docs/results/physics-pair-2026-12-24/pair.log
"""

import dataclasses
import pathlib

import numpy as np

from pi_jax.analysis.curves import plot_learning_curves
from pi_jax.analysis.runs import load_run

HERE = pathlib.Path(__file__).parent
RUNS = {"mjx": "results/gym/Hopper-v5-pi", "mujoco": "results/physics/Hopper-v5-pi"}


def main():
    runs = {physics: load_run(path) for physics, path in RUNS.items()}
    labelled = [dataclasses.replace(run, policy=f"pi[physics={physics}]") for physics, run in runs.items()]
    plot_learning_curves(labelled, HERE / "curves.png")
    for metric in ("average_reward", "final_reward"):
        values = {physics: np.array(list(getattr(run, metric).values())) for physics, run in runs.items()}
        for physics, v in values.items():
            seeds = ", ".join(f"{x:,.0f}" for x in v)
            print(f"{metric}, {physics}: {seeds}; mean {v.mean():,.0f}, sd {v.std(ddof=1):,.0f}")
        a, b = values["mujoco"], values["mjx"]
        error = np.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b))
        difference = a.mean() - b.mean()
        print(f"{metric}: C MuJoCo - MJX = {difference:+,.0f}, {difference / error:+.2f} standard errors")
    print(f"wall seconds: MJX {runs_wall('mjx'):,.0f}, C MuJoCo {runs_wall('mujoco'):,.0f}")


def runs_wall(physics: str) -> float:
    import json

    return json.loads((pathlib.Path(RUNS[physics]) / "summary.json").read_text())["wall_seconds"]


if __name__ == "__main__":
    main()
