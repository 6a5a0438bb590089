"""Each learner beside PPO (pi_jax/analysis/learners.py): shares worked by hand, and the committed
hopper ACKTR campaign's table."""

import math
import pathlib

import numpy as np
from conftest import ROOT

from pi_jax.analysis.learners import learners_table, share_of_ppo
from pi_jax.analysis.runs import RunCurves, load_run, with_variant_labels


def curves(env: str, label: str, finals: tuple[float, ...]) -> RunCurves:
    rewards = dict(enumerate(finals, start=1))
    return RunCurves(
        pathlib.Path(label), env, label, list(rewards), np.zeros(0), np.zeros((2, 0)), rewards, rewards, None, []
    )


def test_each_learner_reads_as_a_share_of_the_same_policys_ppo_run():
    runs = [
        curves("Hopper-v5", "pi", (1000.0, 3000.0)),
        curves("Hopper-v5", "pi/acktr", (1800.0, 1800.0)),
        curves("Hopper-v5", "pi/acktr[acktr_cont]", (1800.0, 2000.0)),
        curves("Hopper-v5", "mlp", (100.0, 100.0)),  # no other learner: no row
        curves("Hopper-v5", "scn/acktr", (5.0, 5.0)),  # no PPO run to compare with: no row
        curves("Reacher-v5", "pi", (-10.0, -10.0)),
        curves("Reacher-v5", "pi/acktr", (-5.0, -5.0)),
    ]
    lines = learners_table(runs).splitlines()
    assert lines[:7] == [
        "| task | run | average reward | average vs PPO | final reward | final vs PPO |",
        "| --- | --- | --- | --- | --- | --- |",
        "| Hopper-v5 | pi | 2000.0 ± 1000.0 | – | 2000.0 ± 1000.0 | – |",
        "| Hopper-v5 | pi/acktr | 1800.0 ± 0.0 | 90% | 1800.0 ± 0.0 | 90% |",
        "| Hopper-v5 | pi/acktr[acktr_cont] | 1900.0 ± 100.0 | 95% | 1900.0 ± 100.0 | 95% |",
        "| Reacher-v5 | pi | -10.0 ± 0.0 | – | -10.0 ± 0.0 | – |",
        "| Reacher-v5 | pi/acktr | -5.0 ± 0.0 | – | -5.0 ± 0.0 | – |",  # a share of a negative return: none
    ]
    assert "final reward of pi/acktr at least 90% of pi's (PPO's): on 1 of 1 tasks" in lines
    assert "final reward of pi/acktr[acktr_cont] at least 90% of pi's (PPO's): on 1 of 1 tasks" in lines
    assert learners_table(runs[:1] + runs[3:4]) is None  # PPO alone
    assert math.isnan(share_of_ppo(1.0, 0.0)) and share_of_ppo(1.0, 4.0) == 0.25


def test_the_committed_hopper_acktr_runs_reach_under_half_and_under_two_thirds_of_ppo():
    dirs = [
        "table1/brax-hopper-pi",
        "table1/brax-hopper-mlp",
        "acktr/brax-hopper-pi-acktr",
        "acktr/brax-hopper-mlp-acktr",
    ]
    runs = with_variant_labels([load_run(ROOT / "results" / d) for d in dirs])
    lines = learners_table(runs).splitlines()
    assert lines[2:6] == [  # docs/results.md's ACKTR table, as shares
        "| brax-hopper | pi | 2031.5 ± 191.1 | – | 2813.8 ± 821.2 | – |",
        "| brax-hopper | pi/acktr | 821.8 ± 127.0 | 40% | 1201.7 ± 94.5 | 43% |",
        "| brax-hopper | mlp | 1403.4 ± 627.0 | – | 1761.9 ± 967.6 | – |",
        "| brax-hopper | mlp/acktr | 806.6 ± 67.2 | 57% | 1057.7 ± 101.2 | 60% |",
    ]
    assert "final reward of mlp/acktr at least 90% of mlp's (PPO's): on 0 of 1 tasks" in lines
