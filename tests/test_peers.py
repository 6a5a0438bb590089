"""Our curves read at 1M env steps beside CleanRL's and the RL Zoo's PPO (pi_jax/analysis/peers.py)."""

import pathlib

import numpy as np
import pytest

from pi_jax.analysis.peers import peer_scores, peers_table, read_at
from pi_jax.analysis.runs import RunCurves

STEPS = np.arange(1, 977) * 2048  # the paper preset's updates, 2M steps


def curves(env: str, policy: str, returns: np.ndarray) -> RunCurves:
    seeds = list(range(1, len(returns) + 1))
    steps = STEPS[: returns.shape[1]]
    return RunCurves(pathlib.Path("x"), env, policy, seeds, steps, returns, {}, {}, None, [])


def test_a_seed_is_read_as_its_mean_return_over_the_last_50k_steps_before_1m():
    rising = np.vstack([STEPS / 1000.0, np.where(STEPS <= 960_000, np.nan, 7.0)])
    inside = STEPS[(STEPS > 950_000) & (STEPS <= 1_000_000)]
    assert inside[0] == 950_272 and inside[-1] == 999_424  # 24 updates
    assert read_at(curves("Hopper-v5", "pi", rising)) == pytest.approx([inside.mean() / 1000.0, 7.0])
    assert read_at(curves("Hopper-v5", "pi", rising[:, :400])) == []  # stopped before 1M steps


def test_the_peers_table_has_our_policies_then_each_peer_on_the_tasks_they_report():
    runs = [
        curves("Walker2d-v5", "mlp", np.full((2, len(STEPS)), 1000.0) + [[0.0], [200.0]]),
        curves("Walker2d-v5", "pi", np.full((1, len(STEPS)), 3000.0)),
        curves("brax-hopper", "pi", np.full((1, len(STEPS)), 5.0)),  # no peer reports brax's tasks
    ]
    lines = peers_table(runs).splitlines()
    assert lines[0] == "| task | pi at 1M | mlp at 1M | CleanRL PPO | RL Zoo PPO |"
    assert lines[2] == "| Walker2d-v5 | 3000 ± 0 | 1100 ± 100 | 2288 ± 572 (v4) | 3479 ± 822 (v3) |"
    assert len([line for line in lines if line.startswith("| ")]) == 3
    assert peers_table(runs[2:]) is None


def test_the_published_scores_are_the_three_main_tasks_at_1m_steps():
    scores = {(p.source, p.task): p for p in peer_scores()}
    assert {task for _, task in scores} == {"Hopper-v5", "Walker2d-v5", "HalfCheetah-v5"}
    assert (scores["cleanrl", "Hopper-v5"].mean, scores["cleanrl", "Hopper-v5"].std) == (2383, 272)
    assert all(p.steps == 1_000_000 for p in scores.values())
