"""The report's claim lines: PI against SCN and MLP, counted and as a mean relative gain."""

import pytest

from pi_jax.analysis.claims import claim_notes, mean_gain
from pi_jax.analysis.tables import paper_table


def stats_of(means: dict[tuple[str, str], float]) -> dict:
    """seed_stats-shaped statistics, {(env, metric, policy): (mean, std, n, seeds)}, of 5 seeds."""
    return {(env, "final_reward", policy): (mean, 0.0, 5, 5) for (env, policy), mean in means.items()}


def test_the_mean_gain_is_relative_to_the_rival_and_keeps_its_sign_for_negative_rewards():
    assert mean_gain([(150.0, 100.0)]) == pytest.approx(0.5)
    assert mean_gain([(-5.0, -10.0)]) == pytest.approx(0.5)  # reacher: -5 is better than -10
    assert mean_gain([(-20.0, -10.0), (300.0, 100.0)]) == pytest.approx((-1.0 + 2.0) / 2)


def test_claims_count_wins_and_gains_over_the_tasks_both_policies_have_beside_the_papers():
    stats = stats_of(
        {
            ("hopper", "pi"): 3000.0,
            ("hopper", "mlp"): 2000.0,
            ("reacher", "pi"): -20.0,
            ("reacher", "mlp"): -10.0,
            ("swimmer", "pi"): 40.0,  # no mlp: left out of the pi-mlp comparison
        }
    )
    (line,) = claim_notes(stats, paper_table(), ["hopper", "reacher", "swimmer"])
    # the paper's final rewards: hopper 2274 against 1449 (+57%), reacher -6.7 against -6.6 (-2%)
    assert line == "final reward: PI > MLP on 1 of 2 tasks, mean gain -25% (the paper: 1 of 2, +28%)"


def test_the_papers_own_table_gives_a_far_smaller_average_gain_than_its_text_claims():
    """The paper's text claims 122% (MLP) and 126% (SCN) more average reward; its Table 1's
    mean per-task gain is +9% and +18% (a fact about the data file, said in the README)."""
    paper = paper_table()
    envs = sorted({env for env, _, _ in paper})
    for rival, expected in (("mlp", 0.09), ("scn", 0.18)):
        pairs = [(paper[(e, "average_reward", "pi")], paper[(e, "average_reward", rival)]) for e in envs]
        assert mean_gain(pairs) == pytest.approx(expected, abs=0.005)
