"""Paired statistics and G^2 tests, against scipy and against hand calculations."""

import math

import numpy as np
import pytest
from scipy import stats

from drivermodel.fitting import homogeneity, markov_against_iid
from study.statistics import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, gap_recovered, paired_difference

RNG = np.random.default_rng(3)
BASE = RNG.normal(48.0, 1.0, 30)
IDEAL = BASE + 2.0 + RNG.normal(0.0, 0.3, 30)
SMPC = BASE + 0.3 + RNG.normal(0.0, 0.3, 30)


def test_the_paired_interval_is_scipys_ttest_rel_interval():
    d = paired_difference(SMPC, BASE, level=0.9)
    ci = stats.ttest_rel(SMPC, BASE).confidence_interval(confidence_level=0.9)
    assert d.value == pytest.approx(np.mean(SMPC - BASE)) and d.n == 30
    assert (d.low, d.high) == pytest.approx((ci.low, ci.high), rel=1e-12)


def test_the_paired_p_value_is_scipys_ttest_rel_p_value_and_nan_without_an_interval():
    assert paired_difference(SMPC, BASE).p_value == stats.ttest_rel(SMPC, BASE).pvalue
    assert paired_difference([2.0, 3.0, 4.0], [1.0, 2.0, 3.0]).p_value == 0.0  # t is infinite
    assert np.isnan(paired_difference([3.0], [1.0]).p_value) and np.isnan(paired_difference([], []).p_value)


def test_the_paired_interval_of_a_tiny_case_matches_a_hand_calculation():
    # differences 1, 2, 3: mean 2, sd 1, t_{0.975, 2} = 4.3026527 (a table)
    d = paired_difference([1.0, 2.0, 3.0], [0.0, 0.0, 0.0])
    half = 4.3026527 / math.sqrt(3)
    assert (d.value, d.low, d.high) == pytest.approx((2.0, 2.0 - half, 2.0 + half), rel=1e-7)


def test_differences_equal_on_every_seed_give_a_zero_width_interval():
    d = paired_difference([2.0, 3.0, 4.0], [1.0, 2.0, 3.0])
    assert (d.value, d.low, d.high) == (1.0, 1.0, 1.0) and d.excludes_zero()


def test_one_seed_gives_a_value_without_an_interval_and_says_why():
    d = paired_difference([3.0], [1.0])
    assert d.value == 2.0 and np.isnan(d.low) and np.isnan(d.high) and not d.excludes_zero()
    assert str(d) == "+2.000 (no interval: one seed)"
    g = gap_recovered([1.5], [1.0], [2.0])
    assert g.value == 0.5 and not g.has_interval and "one seed" in str(g)


def test_no_seeds_or_a_non_finite_value_is_undefined_and_says_why():
    assert str(paired_difference([], [])) == "undefined (no paired seeds)"
    assert str(paired_difference([1.0, np.nan], [0.0, 0.0])) == "undefined (1 of 2 seeds have a non-finite value)"
    assert str(gap_recovered([1.0, 2.0], [0.0, np.inf], [3.0, 3.0])).startswith("undefined (1 of 2 seeds")


def test_the_gap_interval_is_scipys_paired_bca_bootstrap_with_the_fixed_seed():
    g = gap_recovered(SMPC, BASE, IDEAL)
    ratio = lambda m, b, r, axis=-1: np.mean(m - b, axis=axis) / np.mean(r - b, axis=axis)
    ci = stats.bootstrap((SMPC, BASE, IDEAL), ratio, paired=True, vectorized=True, n_resamples=BOOTSTRAP_RESAMPLES,
                         method="BCa", rng=np.random.default_rng(BOOTSTRAP_SEED)).confidence_interval
    assert g.value == pytest.approx(np.mean(SMPC - BASE) / np.mean(IDEAL - BASE))
    assert (g.low, g.high) == pytest.approx((ci.low, ci.high), rel=1e-12)
    assert g == gap_recovered(SMPC, BASE, IDEAL), "a report must reproduce"


def test_the_gap_interval_of_two_seeds_spans_the_two_single_seed_ratios():
    # With two seeds, a resample is seed 1 twice (ratio 0.2), seed 2 twice (0.6 / 1.01) or
    # both (the estimate), with probabilities 1/4, 1/4, 1/2: both 2.5% tails lie in the single-seed atoms.
    g = gap_recovered([0.2, 0.6], [0.0, 0.0], [1.0, 1.01])
    assert g.value == pytest.approx(0.8 / 2.01)
    assert (g.low, g.high) == pytest.approx((0.2, 0.6 / 1.01))


def test_a_reference_equal_to_its_baseline_on_every_seed_gives_an_undefined_gap():
    same = np.full(5, 50.0)
    g = gap_recovered(same, same, same)
    assert np.isnan(g.value) and str(g) == "undefined (the reference equals the baseline on every seed)"


def test_a_gap_whose_denominator_interval_includes_zero_has_no_interval():
    g = gap_recovered([0.1, 0.3, 0.2], [0.0, 0.0, 0.0], [1.0, -0.5, 0.4])
    assert np.isfinite(g.value) and np.isnan(g.low) and np.isnan(g.high) and "includes 0" in g.undefined


def test_resamples_that_divide_by_zero_are_counted_not_dropped():
    # The gain is 0 on one seed of five: the t interval of the gain excludes 0, but a few
    # of the resamples draw that seed five times and divide by 0.
    g = gap_recovered([0.0, 2.0, 2.5, 3.0, 2.0], np.zeros(5), [0.0, 5.0, 5.0, 5.0, 5.1])
    assert np.isfinite(g.value) and np.isnan(g.low) and np.isnan(g.high)
    assert g.undefined.endswith(f"of {BOOTSTRAP_RESAMPLES} resamples divide by a zero gain")
    assert int(g.undefined.split()[0]) > 0


def test_a_method_equal_to_its_baseline_recovers_exactly_none_of_the_gap():
    g = gap_recovered(BASE, BASE, IDEAL)
    assert (g.value, g.low, g.high) == (0.0, 0.0, 0.0)


# G^2 tests of drivermodel.fitting

TABLE = np.array([[3.0, 0.0, 4.0], [0.0, 0.0, 0.0], [5.0, 0.0, 1.0]])
"""A 2x2 table of counts [[3, 4], [5, 1]] padded with a bin never left and a bin never entered."""


def test_markov_against_iid_matches_a_hand_calculation_and_ignores_unseen_bins():
    # rows 7, 6; columns 8, 5; 13 transitions: E = outer(rows, columns) / 13
    g2 = 2 * (3 * math.log(3 * 13 / 56) + 4 * math.log(4 * 13 / 35) + 5 * math.log(5 * 13 / 48)
              + 1 * math.log(1 * 13 / 30))
    test = markov_against_iid(TABLE)
    assert test.g2 == pytest.approx(g2, rel=1e-12) and test.df == 1
    assert test.p_value == pytest.approx(stats.chi2.sf(g2, 1), rel=1e-12)


def test_markov_against_iid_is_scipys_log_likelihood_contingency_test():
    counts = np.array([[40.0, 12, 3, 0], [10, 55, 9, 0], [2, 11, 30, 0], [0, 0, 0, 0]])
    expected = stats.chi2_contingency(counts[:3, :3], correction=False, lambda_="log-likelihood")
    test = markov_against_iid(counts)
    assert (test.g2, test.df, test.p_value) == pytest.approx((expected.statistic, expected.dof, expected.pvalue))


def test_markov_against_iid_of_a_single_visited_row_has_no_degrees_of_freedom():
    counts = np.zeros((3, 3))
    counts[1] = [4, 5, 6]
    assert markov_against_iid(counts).to_json() == {"g2": 0.0, "df": 0, "p_value": 1.0}
    assert markov_against_iid(np.zeros((3, 3))).to_json() == {"g2": 0.0, "df": 0, "p_value": 1.0}


def test_homogeneity_adds_the_per_row_contingency_tests_and_their_degrees_of_freedom():
    first = np.array([[3.0, 0.0, 4.0], [2.0, 2.0, 0.0], [0.0, 0.0, 0.0]])
    second = np.array([[5.0, 0.0, 1.0], [0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    # Row 0 is the 2x2 table above (df 1); row 1 and row 2 are each seen by one half only (df 0).
    g2 = 2 * (3 * math.log(3 * 13 / 56) + 4 * math.log(4 * 13 / 35) + 5 * math.log(5 * 13 / 48)
              + 1 * math.log(1 * 13 / 30))
    test = homogeneity([first, second])
    assert test.g2 == pytest.approx(g2, rel=1e-12) and test.df == 1
    assert test.p_value == pytest.approx(stats.chi2.sf(g2, 1), rel=1e-12)
