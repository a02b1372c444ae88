"""Paired comparisons of controllers over common random numbers (seeds).

Every controller runs on the same seeds, so the same lights and driver errors; a
comparison is therefore a paired difference per seed, with a Student-t interval, and a
gap recovered is a ratio of paired mean differences, with a percentile bootstrap
interval over seeds (seeded, so reports are reproducible).
"""

from dataclasses import dataclass

import numpy as np
from scipy import stats

BOOTSTRAP_SEED = 20161
BOOTSTRAP_RESAMPLES = 10_000


@dataclass(frozen=True)
class Estimate:
    """A point estimate with its 95% interval and the number of paired seeds."""

    value: float
    low: float
    high: float
    n: int

    def excludes_zero(self) -> bool:
        return self.low > 0 or self.high < 0

    def __str__(self) -> str:
        if not np.isfinite(self.value):
            return "n/a"
        return f"{self.value:+.3f} [{self.low:+.3f}, {self.high:+.3f}]"


def paired_difference(a: np.ndarray, b: np.ndarray, level: float = 0.95) -> Estimate:
    """Mean of ``a - b`` over paired seeds, with a t interval."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    n = d.size
    if n == 0:
        return Estimate(np.nan, np.nan, np.nan, 0)
    mean = float(d.mean())
    if n < 2:
        return Estimate(mean, np.nan, np.nan, n)
    half = float(stats.t.ppf(0.5 + level / 2, n - 1) * d.std(ddof=1) / np.sqrt(n))
    return Estimate(mean, mean - half, mean + half, n)


def gap_recovered(method: np.ndarray, baseline: np.ndarray, reference: np.ndarray, level: float = 0.95) -> Estimate:
    """(method - baseline) / (reference - baseline) of paired means, with a bootstrap interval.

    For example (smpc - passive) / (ideal - passive): 0 is no better than passive, 1
    is as good as the reference.
    """
    m, b, r = (np.asarray(x, dtype=float) for x in (method, baseline, reference))
    n = m.size
    if n == 0:
        return Estimate(np.nan, np.nan, np.nan, 0)

    def ratio(idx):
        gap = (r[idx] - b[idx]).mean(axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            return (m[idx] - b[idx]).mean(axis=-1) / gap

    value = float(ratio(np.arange(n)))
    if n < 2:
        return Estimate(value, np.nan, np.nan, n)
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    samples = ratio(rng.integers(0, n, size=(BOOTSTRAP_RESAMPLES, n)))
    samples = samples[np.isfinite(samples)]
    low, high = np.percentile(samples, [50 * (1 - level), 50 * (1 + level)])
    return Estimate(value, float(low), float(high), n)
