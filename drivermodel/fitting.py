"""Offline fits of driver profiles from recorded error sequences, with diagnostics.

Input is a list of runs, each a sequence of error bins at the control step; transitions
are counted only within a run. The profile's Q is the Dirichlet posterior mean, with a
95% credible interval per cell (see :mod:`drivermodel.estimation`). Diagnostics:

* **first order against iid**: a likelihood-ratio (G^2) test of the Markov chain against
  independent errors with the same marginal; a small p-value says the errors do carry
  memory, which is what a scenario tree exploits;
* **homogeneity**: G^2 tests that the first and second halves (and, with several runs,
  the runs) share one chain; a small p-value says the driver changed;
* **held-out log-likelihood**: the chain fitted on the first 80% of every run, scored
  per transition on the last 20%, beside iid and the prior's chain.
"""

from dataclasses import dataclass

import numpy as np

from drivermodel.bins import ErrorBins
from drivermodel.chain import MarkovChain
from drivermodel.estimation import DirichletPrior, credible_intervals, posterior_mean
from drivermodel.profile import DriverProfile, now_iso
from sim import software_version

HELD_OUT_FRACTION = 0.2
MAX_BINS = 50
"""The most error bins a profile is fitted with: Q holds K^2 cells, and the intervals,
tests and held-out scores are computed per row, so K is bounded where bins are read."""


@dataclass(frozen=True)
class GTest:
    """A likelihood-ratio test: statistic G^2, degrees of freedom, p-value."""

    g2: float
    df: int
    p_value: float

    def to_json(self) -> dict:
        return {"g2": self.g2, "df": self.df, "p_value": self.p_value}


def transition_counts(runs: list[np.ndarray], n: int) -> np.ndarray:
    """Counts of transitions a -> b within each run (never across runs)."""
    counts = np.zeros((n, n))
    for run in runs:
        run = np.asarray(run, dtype=np.int64)
        if run.size >= 2:
            np.add.at(counts, (run[:-1], run[1:]), 1.0)
    return counts


def _contingency_g(table: np.ndarray) -> tuple[float, int]:
    """G^2 and degrees of freedom of a contingency table, its all-zero rows and columns left out.

    A row or column never seen carries no information and no degree of freedom; a table
    left with one row or one column has 0 degrees of freedom and G^2 = 0.
    """
    table = np.asarray(table, dtype=float)
    table = table[table.sum(axis=1) > 0][:, table.sum(axis=0) > 0]
    if table.shape[0] < 2 or table.shape[1] < 2:
        return 0.0, 0
    from scipy import stats  # here, as below: scipy.stats takes 2 s to load, and a session fits no profile
    result = stats.chi2_contingency(table, correction=False, lambda_="log-likelihood")
    return float(result.statistic), int(result.dof)


def _g_test(g2: float, df: int) -> GTest:
    from scipy import stats
    return GTest(g2, df, float(stats.chi2.sf(g2, df)) if df > 0 else 1.0)


def markov_against_iid(counts: np.ndarray) -> GTest:
    """G^2 test of first-order dependence: are next-bin frequencies the same from every row?

    The contingency test of independence of the transition counts (from-bin x to-bin), by
    :func:`scipy.stats.chi2_contingency` with the log-likelihood statistic; bins never
    left or never entered are left out, with their degrees of freedom.
    """
    return _g_test(*_contingency_g(counts))


def homogeneity(groups: list[np.ndarray]) -> GTest:
    """G^2 test that several count matrices come from one chain.

    For each from-bin, the contingency test of groups x to-bin counts (groups that never
    left the bin and to-bins never entered from it are left out); the statistics and
    their degrees of freedom add up over the from-bins.
    """
    if not groups:
        return _g_test(0.0, 0)
    g2, df = 0.0, 0
    for a in range(groups[0].shape[0]):
        row_g2, row_df = _contingency_g(np.array([g[a] for g in groups]))
        g2, df = g2 + row_g2, df + row_df
    return _g_test(g2, df)


def held_out_loglik(runs: list[np.ndarray], n: int, prior: DirichletPrior) -> dict:
    """Mean log-likelihood per held-out transition of the fitted chain, of iid and of the prior's chain."""
    train, test = [], []
    for run in runs:
        cut = int(round(len(run) * (1.0 - HELD_OUT_FRACTION)))
        train.append(run[:cut])
        test.append(run[max(cut - 1, 0):])  # its first transition starts where training ends
    fitted = posterior_mean(transition_counts(train, n), prior)
    marginal = np.bincount(np.concatenate(train).astype(int), minlength=n) + 0.5 if train else np.ones(n)
    marginal = marginal / marginal.sum()
    prior_q = prior.concentration / prior.concentration.sum(axis=1, keepdims=True)
    counts = transition_counts(test, n)
    m = counts.sum()
    if m == 0:
        return {"transitions": 0, "chain": None, "iid": None, "prior": None}
    score = lambda q: float(np.sum(counts * np.log(q)) / m)
    return {"transitions": int(m), "chain": score(fitted), "iid": score(np.tile(marginal, (n, 1))),
            "prior": score(prior_q)}


def fit_profile(runs: list[np.ndarray], bins: ErrorBins, prior: DirichletPrior, driver_id: str,
                sources: list[str], out_of_range: int = 0, level: float = 0.95) -> DriverProfile:
    """A driver profile fitted from runs of error bins, its diagnostics in ``extra["diagnostics"]``."""
    n = bins.size
    runs = [np.asarray(r, dtype=np.int64) for r in runs if len(r) > 0]
    counts = transition_counts(runs, n)
    lower, upper = credible_intervals(counts, prior, level)
    halves = [transition_counts([r[: len(r) // 2] for r in runs], n),
              transition_counts([r[len(r) // 2:] for r in runs], n)]
    diagnostics = {
        "transitions": int(counts.sum()),
        "runs": len(runs),
        "out_of_range_errors": int(out_of_range),
        "visits_per_row": counts.sum(axis=1).astype(int).tolist(),
        "markov_vs_iid": markov_against_iid(counts).to_json(),
        "homogeneity_halves": homogeneity(halves).to_json(),
        "homogeneity_runs": homogeneity([transition_counts([r], n) for r in runs]).to_json()
        if len(runs) > 1 else None,
        "held_out_loglik_per_transition": held_out_loglik(runs, n, prior),
    }
    return DriverProfile(
        driver_id=driver_id, bins=bins, chain=MarkovChain(posterior_mean(counts, prior)), counts=counts.astype(int),
        prior=prior.to_json(), n_samples=int(sum(len(r) for r in runs)), lower=lower, upper=upper,
        sources=sources, created=now_iso(), software_version=software_version(), interval_level=level,
        extra={"diagnostics": diagnostics, "illustrative": False, "measured": True})
