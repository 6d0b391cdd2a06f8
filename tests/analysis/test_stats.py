"""Statistics over seeds, against hand computations."""

from __future__ import annotations

import numpy as np
import pytest

from rfl.analysis import stats


def test_mean_std_per_condition_with_std_factor():
    scores = np.array([[0.0, 1.0], [1.0, 1.0], [2.0, 1.0], [3.0, 1.0]])  # (4 seeds, 2 conditions)
    mean, err = stats.mean_std(scores, std_factor=0.25)
    np.testing.assert_allclose(mean, [1.5, 1.0])
    # population std of 0, 1, 2, 3 is sqrt(1.25)
    np.testing.assert_allclose(err, [0.25 * np.sqrt(1.25), 0.0])
    _, half = stats.mean_std(scores, std_factor=0.5)
    np.testing.assert_allclose(half, 2 * err)
    _, sample = stats.mean_std(scores, ddof=1)
    np.testing.assert_allclose(sample[0], np.sqrt(5.0 / 3.0))


def test_mean_std_of_one_seed_is_zero_width():
    mean, err = stats.mean_std(np.array([0.4]), std_factor=0.25)
    assert mean == pytest.approx(0.4) and err == 0.0


def test_iqm_drops_a_quarter_from_each_end():
    # 8 values: drop 2 lowest and 2 highest, mean of 3, 4, 5, 6.
    assert stats.interquartile_mean(np.array([8.0, 1, 7, 2, 6, 3, 5, 4])) == pytest.approx(4.5)
    # Outliers do not move it: mean of 0.5, 0.5.
    assert stats.interquartile_mean(np.array([-100.0, 0.5, 0.5, 100.0])) == pytest.approx(0.5)
    # Fewer than 4 values: nothing is dropped.
    assert stats.interquartile_mean(np.array([0.0, 0.0, 0.9])) == pytest.approx(0.3)
    # 10 values: floor(2.5) = 2 dropped from each end, mean of 2..7.
    assert stats.interquartile_mean(np.arange(10.0)) == pytest.approx(4.5)


def test_iqm_per_condition_and_aggregate():
    scores = np.array([[1.0, 10.0], [2.0, 20.0], [3.0, 30.0], [100.0, 40.0]])
    np.testing.assert_allclose(stats.interquartile_mean(scores, axis=0), [2.5, 25.0])
    # All 8 values sorted: 1 2 3 10 20 30 40 100 -> middle four 3 10 20 30.
    assert stats.aggregate_iqm(scores) == pytest.approx(15.75)
    assert stats.aggregate_mean(scores) == pytest.approx(np.mean([26.5, 25.0]))


def test_iqm_matches_scipy_trim_mean():
    scipy_stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(3)
    for n in (1, 3, 4, 5, 9, 40):
        x = rng.normal(size=(n, 3))
        np.testing.assert_allclose(
            stats.interquartile_mean(x), scipy_stats.trim_mean(x, 0.25, axis=0)
        )


@pytest.mark.parametrize(
    "bad",
    [np.zeros((0, 2)), np.zeros((2, 2, 2)), np.array([0.1, np.nan]), np.array([np.inf])],
)
def test_bad_scores_are_rejected(bad):
    with pytest.raises(ValueError, match="scores"):
        stats.mean_std(bad)


def test_bootstrap_of_constant_data_collapses():
    ci = stats.stratified_bootstrap_ci(
        np.full((5, 3), 0.7), rng=np.random.default_rng(0), n_bootstrap=100
    )
    np.testing.assert_allclose(ci.point, 0.7)
    np.testing.assert_allclose(ci.lower, 0.7)
    np.testing.assert_allclose(ci.upper, 0.7)


def test_bootstrap_interval_contains_the_point_estimate():
    scores = np.random.default_rng(1).uniform(size=(10, 4))
    for aggregate in (stats.iqm_per_condition, stats.mean_per_condition):
        ci = stats.stratified_bootstrap_ci(scores, aggregate, rng=np.random.default_rng(2))
        assert ci.point.shape == ci.lower.shape == ci.upper.shape == (4,)
        assert np.all(ci.lower <= ci.point) and np.all(ci.point <= ci.upper)
        assert np.all(ci.lower < ci.upper)
    ci = stats.stratified_bootstrap_ci(scores, stats.aggregate_iqm, rng=np.random.default_rng(2))
    assert ci.point.shape == () and ci.lower <= ci.point <= ci.upper


def test_bootstrap_is_reproducible_from_the_rng_alone():
    scores = np.random.default_rng(1).uniform(size=(6, 2))
    a = stats.stratified_bootstrap_ci(scores, rng=np.random.default_rng(7), n_bootstrap=300)
    b = stats.stratified_bootstrap_ci(scores, rng=np.random.default_rng(7), n_bootstrap=300)
    c = stats.stratified_bootstrap_ci(scores, rng=np.random.default_rng(8), n_bootstrap=300)
    np.testing.assert_array_equal(a.lower, b.lower)
    assert not np.array_equal(a.lower, c.lower)


def test_bootstrap_resamples_within_each_stratum():
    # Column 0 holds 0, 1, 2 and column 1 holds 10, 11, 12 (row i: i, 10 + i).
    scores = np.array([[0.0, 10.0], [1.0, 11.0], [2.0, 12.0]])
    draws = [stats._resample(scores, np.random.default_rng(s)) for s in range(20)]
    # Values never leave their column (stratum)...
    assert all(
        set(d[:, 0]) <= {0.0, 1.0, 2.0} and set(d[:, 1]) <= {10.0, 11.0, 12.0} for d in draws
    )
    # ...and the columns are drawn independently, not as whole rows.
    assert any(np.any(d[:, 1] - d[:, 0] != 10.0) for d in draws)


def test_bootstrap_coverage_on_normal_data_is_plausible():
    # 400 independent conditions of 30 seeds each from N(0.5, 0.1): the 95 % interval of
    # each condition's mean should contain 0.5 for roughly 95 % of them (the percentile
    # bootstrap under-covers slightly at n = 30).
    rng = np.random.default_rng(12345)
    scores = rng.normal(0.5, 0.1, size=(30, 400))
    ci = stats.stratified_bootstrap_ci(scores, stats.mean_per_condition, rng=rng, n_bootstrap=1000)
    coverage = np.mean((ci.lower <= 0.5) & (ci.upper >= 0.5))
    assert 0.88 <= coverage <= 0.99
    # A 50 % interval covers about half as often.
    ci50 = stats.stratified_bootstrap_ci(
        scores, stats.mean_per_condition, rng=rng, n_bootstrap=1000, confidence=0.5
    )
    assert 0.4 <= np.mean((ci50.lower <= 0.5) & (ci50.upper >= 0.5)) <= 0.6


def test_bootstrap_one_dimensional_scores():
    ci = stats.stratified_bootstrap_ci(
        np.array([0.1, 0.2, 0.3, 0.4]), stats.mean_per_condition, rng=np.random.default_rng(0)
    )
    assert ci.point == pytest.approx(0.25)
    assert 0.1 <= ci.lower < 0.25 < ci.upper <= 0.4


@pytest.mark.parametrize(
    ("kw", "match"), [({"confidence": 1.0}, "confidence"), ({"n_bootstrap": 0}, "n_bootstrap")]
)
def test_bootstrap_rejects_bad_settings(kw, match):
    with pytest.raises(ValueError, match=match):
        stats.stratified_bootstrap_ci(np.ones(3), rng=np.random.default_rng(0), **kw)
