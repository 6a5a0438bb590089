"""rliable's estimators (pi_jax.analysis.aggregate) on worked examples and cases with a known answer."""

import numpy as np
import pytest

from pi_jax.analysis import aggregate

# 5 runs x 3 tasks of two policies. The reference values were computed from these matrices with
# rliable 1.2.0 itself (metrics.aggregate_iqm, aggregate_mean, aggregate_median,
# probability_of_improvement; installed beside pandas 2.3.3, since its arch does not import with 3).
X = np.array([[1.0, 10.0, 0.2], [2.0, 30.0, 0.4], [4.0, 20.0, 0.9], [8.0, 40.0, 0.1], [3.0, 50.0, 0.5]])
Y = np.array([[2.0, 25.0, 0.3], [2.0, 35.0, 0.6], [1.0, 15.0, 0.1], [5.0, 45.0, 0.7], [3.0, 20.0, 0.5]])


def test_point_estimates_equal_rliables():
    assert aggregate.iqm(X) == pytest.approx(5.488888888888889, rel=1e-12)
    assert aggregate.mean(X) == pytest.approx(11.340000000000002, rel=1e-12)
    assert aggregate.median(X) == pytest.approx(3.6, rel=1e-12)
    assert aggregate.probability_of_improvement(X, Y) == pytest.approx(0.5266666666666667, rel=1e-12)
    assert aggregate.probability_of_improvement(Y, X) == pytest.approx(0.4733333333333334, rel=1e-12)


def test_iqm_is_the_mean_of_the_middle_half():
    scores = np.arange(1.0, 9.0).reshape(8, 1)  # 8 runs of one task: the middle half is 3, 4, 5, 6
    assert aggregate.iqm(scores) == 4.5
    assert aggregate.iqm(np.array([[1.0], [2.0], [3.0], [1000.0]])) == 2.5  # an outlier does not count


def test_probability_of_improvement_counts_pairs_and_halves_ties():
    assert aggregate.probability_of_improvement(np.array([[1.0], [3.0]]), np.array([[2.0], [2.0]])) == 0.5
    assert aggregate.probability_of_improvement(np.array([[2.0]]), np.array([[2.0]])) == 0.5
    assert aggregate.probability_of_improvement(np.array([[3.0], [4.0]]), np.array([[1.0], [3.5]])) == 0.75


def test_identical_policies_are_a_coin_flip_inside_the_interval():
    scores = np.random.default_rng(1).normal(size=(5, 7))
    point, low, high = aggregate.interval(aggregate.probability_of_improvement, scores, scores.copy(), reps=2000)
    assert point == 0.5 and low < 0.5 < high


def test_a_policy_shifted_up_by_more_than_the_spread_always_improves():
    scores = np.random.default_rng(2).uniform(size=(5, 7))
    point, low, high = aggregate.interval(aggregate.probability_of_improvement, scores + 2.0, scores, reps=2000)
    assert (point, low, high) == (1.0, 1.0, 1.0)


def test_the_bootstrap_resamples_runs_within_each_task():
    # every run of task t scores t: resampling runs within a task changes nothing, so the
    # interval collapses onto the point; resampling across tasks would not
    scores = np.tile(np.arange(7.0), (5, 1))
    assert aggregate.interval(aggregate.mean, scores, reps=500) == (3.0, 3.0, 3.0)
    resampled = aggregate.stratified_resamples(scores, 10, np.random.default_rng(0))
    assert resampled.shape == (10, 5, 7) and (resampled == scores).all()


def test_interval_covers_the_point_and_narrows_with_more_runs():
    rng = np.random.default_rng(3)
    few = rng.normal(size=(5, 7))
    many = rng.normal(size=(100, 7))
    point, low, high = aggregate.interval(aggregate.iqm, few, reps=2000)
    assert low <= point <= high
    _, low_many, high_many = aggregate.interval(aggregate.iqm, many, reps=2000)
    assert high_many - low_many < high - low


def test_iqm_curve_is_the_iqm_over_seeds_at_each_point_with_a_bootstrap_band():
    curves = np.array([[1.0, 10.0], [2.0, 20.0], [3.0, 30.0], [100.0, 40.0]])  # 4 seeds x 2 points
    point, low, high = aggregate.iqm_curve(curves, reps=500)
    np.testing.assert_allclose(point, [2.5, 25.0])  # the middle two seeds at each point
    assert (low <= point).all() and (point <= high).all() and (high > low).all()
    same = np.tile([[1.0, 2.0, 3.0]], (5, 1))  # identical seeds: the band collapses on the line
    assert all((x == [1.0, 2.0, 3.0]).all() for x in aggregate.iqm_curve(same, reps=100))
    late = curves.copy()
    late[0, 0] = np.nan  # a seed without a value yet: no point there
    assert np.isnan(aggregate.iqm_curve(late, reps=100)[0][0])
