"""Estimating Q: the online estimator, the offline fit, its intervals and diagnostics."""

import numpy as np
from hypothesis import given, settings, strategies as st

from drivermodel.bins import ErrorBins
from drivermodel.chain import MarkovChain
from drivermodel.estimation import DirichletPrior, TransitionEstimator, credible_intervals, posterior_mean
from drivermodel.fitting import fit_profile, homogeneity, markov_against_iid, transition_counts
from drivermodel.synthetic import PAPER_BINS_SCENARIO_1, PAPER_TRANSITION

PAPER = MarkovChain(np.array(PAPER_TRANSITION))
BINS = ErrorBins(np.array(PAPER_BINS_SCENARIO_1))
OVERSHOOT = MarkovChain(np.array([[0.02, 0.05, 0.18, 0.40, 0.35], [0.03, 0.07, 0.30, 0.40, 0.20],
                                  [0.10, 0.20, 0.40, 0.20, 0.10], [0.20, 0.40, 0.30, 0.07, 0.03],
                                  [0.35, 0.40, 0.18, 0.05, 0.02]]))


def max_row_tv(a, b) -> float:
    return float(0.5 * np.abs(a - b).sum(axis=1).max())


def test_the_fit_recovers_a_known_q_from_a_long_sequence():
    states = OVERSHOOT.simulate(100_000, seed=1)
    profile = fit_profile([states], BINS, DirichletPrior.uniform(5, 1.0), "test", ["simulated"])
    assert max_row_tv(profile.chain.transition, OVERSHOOT.transition) < 0.02
    assert profile.n_samples == 100_000 and profile.counts.sum() == 99_999
    assert np.all(profile.lower <= profile.chain.transition) and np.all(profile.chain.transition <= profile.upper)


def test_the_95_percent_intervals_cover_the_truth_at_about_their_nominal_rate():
    paths = OVERSHOOT.simulate_runs(300, 800, seed=2)
    prior = DirichletPrior.uniform(5, 1.0)
    covered = []
    for path in paths:
        lower, upper = credible_intervals(transition_counts([path], 5), prior)
        covered.append(np.mean((lower <= OVERSHOOT.transition) & (OVERSHOOT.transition <= upper)))
    assert 0.92 <= np.mean(covered) <= 0.98


def test_an_interval_can_hold_a_true_zero():
    counts = np.zeros((2, 2))
    counts[0, 0] = 50
    lower, upper = credible_intervals(counts, DirichletPrior.uniform(2, 1.0))
    assert lower[0, 1] == 0.0 and 0.0 < upper[0, 1] < 0.1


def test_the_online_estimator_equals_the_offline_fit_without_forgetting():
    states = PAPER.simulate(3000, seed=3)
    prior = DirichletPrior.from_matrix(PAPER.transition, 10.0, "paper")
    online = TransitionEstimator(prior)
    for s in states:
        online.update(int(s))
    np.testing.assert_allclose(online.counts, transition_counts([states], 5))
    np.testing.assert_allclose(online.transition, posterior_mean(transition_counts([states], 5), prior))


def test_a_row_never_seen_falls_back_to_the_population_not_to_uniform():
    online = TransitionEstimator(DirichletPrior.from_matrix(PAPER.transition, 10.0, "paper"))
    for s in [2, 2, 2, 3, 2, 2]:
        online.update(s)
    np.testing.assert_allclose(online.transition[0], PAPER.transition[0], atol=1e-3)


def test_the_forgetting_estimator_tracks_a_switch_in_the_drivers_chain():
    before, after = PAPER.simulate(4000, seed=4), OVERSHOOT.simulate(1500, seed=5, start=2)
    prior = DirichletPrior.from_matrix(PAPER.transition, 10.0, "paper")
    forgetful, stubborn = TransitionEstimator(prior, forgetting=0.97), TransitionEstimator(prior)
    for s in np.concatenate([before, after]):
        forgetful.update(int(s))
        stubborn.update(int(s))
    middle_rows = slice(1, 4)  # rows visited often enough under both chains
    tv_forgetful = max_row_tv(forgetful.transition[middle_rows], OVERSHOOT.transition[middle_rows])
    tv_stubborn = max_row_tv(stubborn.transition[middle_rows], OVERSHOOT.transition[middle_rows])
    assert tv_forgetful < 0.2 < tv_stubborn


def test_transitions_never_cross_runs():
    runs = [np.array([0, 0, 0]), np.array([4, 4])]
    counts = transition_counts(runs, 5)
    assert counts[0, 0] == 2 and counts[4, 4] == 1 and counts[0, 4] == 0 and counts.sum() == 3
    online = TransitionEstimator(DirichletPrior.uniform(5, 1.0))
    for run in runs:
        for s in run:
            online.update(int(s))
        online.end_run()
    np.testing.assert_array_equal(online.counts, counts)


def test_the_markov_test_detects_memory_and_accepts_independence():
    assert markov_against_iid(transition_counts([OVERSHOOT.simulate(3000, seed=6)], 5)).p_value < 1e-6
    iid = np.random.default_rng(7).integers(0, 5, 3000)
    assert markov_against_iid(transition_counts([iid], 5)).p_value > 0.001


def test_homogeneity_detects_a_driver_who_changed():
    same = homogeneity([transition_counts([PAPER.simulate(3000, seed=s)], 5) for s in (8, 9)])
    changed = homogeneity([transition_counts([PAPER.simulate(3000, seed=10)], 5),
                           transition_counts([OVERSHOOT.simulate(3000, seed=11)], 5)])
    assert same.p_value > 0.001 and changed.p_value < 1e-6


def test_fit_diagnostics_report_held_out_likelihood_better_than_iid_for_a_markov_driver():
    profile = fit_profile([OVERSHOOT.simulate(4000, seed=12), OVERSHOOT.simulate(4000, seed=13)], BINS,
                          DirichletPrior.uniform(5, 1.0), "test", ["simulated"])
    d = profile.extra["diagnostics"]
    assert d["runs"] == 2 and d["homogeneity_runs"]["p_value"] > 0.001
    held = d["held_out_loglik_per_transition"]
    assert held["chain"] > held["iid"] and held["transitions"] > 1000


@given(st.lists(st.floats(-2, 2), min_size=1, max_size=50))
@settings(max_examples=50)
def test_every_error_falls_in_a_bin_and_out_of_range_ones_in_an_end_bin(errors):
    b = BINS.bin_of(np.array(errors))
    assert np.all((b >= 0) & (b < 5))
    e = np.array(errors)
    assert np.all(b[e < -0.3] == 0) and np.all(b[e > 0.3] == 4)
    assert BINS.out_of_range(e).sum() == np.sum((e < -0.3) | (e > 0.3))
    inside = (e >= -0.3) & (e <= 0.3)
    centres = BINS.values_mps2[b[inside]]
    assert np.all(np.abs(e[inside] - centres) <= 0.075 + 1e-12)


def test_quantile_bins_hold_about_equal_shares():
    errors = np.random.default_rng(14).normal(0, 0.2, 10_000)
    bins = ErrorBins.from_quantiles(errors, 5)
    shares = np.bincount(bins.bin_of(errors), minlength=5) / errors.size
    assert np.all(np.abs(shares - 0.2) < 0.06)
