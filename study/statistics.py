"""Paired comparisons of controllers over common random numbers (seeds).

Every controller runs on the same seeds, so the same lights and driver errors; a
comparison is therefore a paired difference per seed, with a Student-t interval
(:func:`scipy.stats.ttest_rel`), and a gap recovered is a ratio of paired mean
differences, with a paired BCa bootstrap interval over seeds (:func:`scipy.stats.bootstrap`,
seeded, so reports are reproducible).

An estimate that cannot be computed is *undefined* and says why (no seeds, a single
seed, non-finite values, a ratio whose denominator cannot be told from zero); it is never
dropped silently nor replaced by a number.
"""

import warnings
from dataclasses import dataclass

import numpy as np
from scipy import stats

LEVEL = 0.95
"""The confidence level of every interval driverloop reports."""
BOOTSTRAP_SEED = 20161
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_METHOD = "BCa"
"""Bias-corrected and accelerated: a ratio of means is biased and skewed in small samples,
which the percentile interval ignores (it is first-order accurate, BCa second-order)."""


@dataclass(frozen=True)
class Estimate:
    """A point estimate with its interval and the number of paired seeds.

    Parameters
    ----------
    value : float
        The point estimate; NaN when it is undefined.
    low, high : float
        The interval's bounds; NaN when there is no interval.
    n : int
        The number of paired seeds it is computed from.
    undefined : str
        Why the value or its interval is undefined; empty when both are defined.
    p_value : float
        The two-sided p value of the test behind the interval, when there is one
        (:func:`paired_difference`'s paired t); NaN otherwise.
    """

    value: float
    low: float
    high: float
    n: int
    undefined: str = ""
    p_value: float = np.nan

    @property
    def has_value(self) -> bool:
        return bool(np.isfinite(self.value))

    @property
    def has_interval(self) -> bool:
        return bool(np.isfinite(self.low) and np.isfinite(self.high))

    def excludes_zero(self) -> bool:
        """Whether the interval lies wholly above or wholly below 0 (False without an interval)."""
        return self.has_interval and (self.low > 0 or self.high < 0)

    def format(self, digits: int = 3) -> str:
        """``+v [+low, +high]``, ``+v (no interval: why)`` or ``undefined (why)``."""
        if not self.has_value:
            return f"undefined ({self.undefined})"
        if not self.has_interval:
            return f"{self.value:+.{digits}f} (no interval: {self.undefined})"
        return f"{self.value:+.{digits}f} [{self.low:+.{digits}f}, {self.high:+.{digits}f}]"

    def __str__(self) -> str:
        return self.format(3)


def _undefined(n: int, reason: str, value: float = np.nan) -> Estimate:
    return Estimate(float(value), np.nan, np.nan, n, reason)


def _paired_arrays(*arrays: np.ndarray) -> tuple[list[np.ndarray], str]:
    """The arrays as floats, and why they cannot be paired ('' when they can)."""
    values = [np.asarray(x, dtype=float).ravel() for x in arrays]
    if len({v.size for v in values}) > 1:
        raise ValueError(f"paired samples must have one value per seed each, got sizes {[v.size for v in values]}")
    n = values[0].size
    if n == 0:
        return values, "no paired seeds"
    bad = int(np.sum(~np.all(np.isfinite(np.vstack(values)), axis=0)))
    if bad:
        return values, f"{bad} of {n} seeds have a non-finite value"
    return values, ""


def paired_difference(a: np.ndarray, b: np.ndarray, level: float = LEVEL) -> Estimate:
    """Mean of ``a - b`` over paired seeds, with the t interval of :func:`scipy.stats.ttest_rel`.

    Parameters
    ----------
    a, b : array_like
        One value per seed each, in the same seed order.
    level : float
        The confidence level of the interval.

    Returns
    -------
    Estimate
        Undefined without seeds or with a non-finite value; without an interval for one
        seed. Differences equal on every seed give a zero-width interval. ``p_value`` is
        the paired t test's (NaN when there is no interval).
    """
    (a, b), reason = _paired_arrays(a, b)
    n = a.size
    if reason:
        return _undefined(n, reason)
    mean = float(np.mean(a - b))
    if n < 2:
        return _undefined(n, "one seed", mean)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)  # zero variance: t is infinite, the interval has width 0
        test = stats.ttest_rel(a, b)
        ci = test.confidence_interval(confidence_level=level)
        p_value = float(test.pvalue)  # 0/0 (equal pairs) warns and gives NaN: inside the filter
    return Estimate(mean, float(ci.low), float(ci.high), n, p_value=p_value)


MIN_BOOTSTRAP_PAIRS = 3
"""Fewest pairs a bootstrap interval is given for: with two, BCa's interval is just their range."""


def bootstrap_paired_difference(a: np.ndarray, b: np.ndarray, level: float = LEVEL) -> Estimate:
    """Mean of ``a - b`` over pairs, with a BCa bootstrap interval (:func:`scipy.stats.bootstrap`).

    Seeded and sized as every bootstrap here (:data:`BOOTSTRAP_SEED`,
    :data:`BOOTSTRAP_RESAMPLES`); beside :func:`paired_difference`'s t interval, it makes no
    normality assumption, which matters at a dozen participants.

    Returns
    -------
    Estimate
        Undefined without pairs or with a non-finite value; without an interval for fewer
        than :data:`MIN_BOOTSTRAP_PAIRS` pairs or when the bootstrap gives no finite one.
        Differences equal on every pair give a zero-width interval.
    """
    (a, b), reason = _paired_arrays(a, b)
    n = a.size
    if reason:
        return _undefined(n, reason)
    d = a - b
    mean = float(d.mean())
    if n < MIN_BOOTSTRAP_PAIRS:
        return _undefined(n, f"fewer than {MIN_BOOTSTRAP_PAIRS} pairs", mean)
    if np.ptp(d) == 0:
        return Estimate(mean, mean, mean, n)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")  # BCa on very few pairs warns of a degenerate distribution
        ci = stats.bootstrap((d,), np.mean, vectorized=True, n_resamples=BOOTSTRAP_RESAMPLES, confidence_level=level,
                             method=BOOTSTRAP_METHOD, rng=np.random.default_rng(BOOTSTRAP_SEED)).confidence_interval
    if not (np.isfinite(ci.low) and np.isfinite(ci.high)):
        return _undefined(n, f"the {BOOTSTRAP_METHOD} interval is not finite", mean)
    return Estimate(mean, float(ci.low), float(ci.high), n)


def _ratio_of_mean_differences(m, b, r, axis=-1):
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.mean(m - b, axis=axis) / np.mean(r - b, axis=axis)


def gap_recovered(method: np.ndarray, baseline: np.ndarray, reference: np.ndarray, level: float = LEVEL) -> Estimate:
    """(method - baseline) / (reference - baseline) of paired means, with a BCa bootstrap interval.

    For example (smpc - passive) / (ideal - passive): 0 is no better than passive, 1
    is as good as the reference.

    Parameters
    ----------
    method, baseline, reference : array_like
        One value per seed each, in the same seed order.
    level : float
        The confidence level of the interval.

    Returns
    -------
    Estimate
        Undefined when the reference equals the baseline on average (or on every seed),
        or when the reference's gain over the baseline has a t interval that includes 0:
        the ratio's confidence set is then unbounded (Fieller), and bootstrap resamples
        would divide by about 0. Should any resample still divide by exactly 0, the
        interval is undefined and says how many did; none is dropped.
    """
    (m, b, r), reason = _paired_arrays(method, baseline, reference)
    n = m.size
    if reason:
        return _undefined(n, reason)
    gain = r - b
    if np.all(gain == 0):
        return _undefined(n, "the reference equals the baseline on every seed")
    if np.mean(gain) == 0:
        return _undefined(n, "the reference's mean gain over the baseline is 0")
    value = float(_ratio_of_mean_differences(m, b, r))
    if n < 2:
        return _undefined(n, "one seed", value)
    denominator = paired_difference(r, b, level)
    if not denominator.excludes_zero():
        return _undefined(n, f"reference − baseline {denominator} includes 0", value)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        result = stats.bootstrap((m, b, r), _ratio_of_mean_differences, paired=True, vectorized=True,
                                 n_resamples=BOOTSTRAP_RESAMPLES, confidence_level=level,
                                 method=BOOTSTRAP_METHOD, rng=np.random.default_rng(BOOTSTRAP_SEED))
    zero = int(np.sum(~np.isfinite(result.bootstrap_distribution)))
    if zero:
        return _undefined(n, f"{zero} of {BOOTSTRAP_RESAMPLES} resamples divide by a zero gain", value)
    if np.ptp(result.bootstrap_distribution) == 0:  # e.g. the method equals the baseline on every seed
        return Estimate(value, value, value, n)
    low, high = float(result.confidence_interval.low), float(result.confidence_interval.high)
    if not (np.isfinite(low) and np.isfinite(high)):
        return _undefined(n, "the BCa interval is not finite", value)
    return Estimate(value, low, high, n)


def verdict(d: Estimate) -> str:
    """``higher``, ``lower``, ``not significant``, ``equal on every seed`` or why there is none."""
    if not d.has_value:
        return f"undefined ({d.undefined})"
    if not d.has_interval:
        return f"no interval ({d.undefined})"
    if d.low == d.high == d.value == 0:
        return "equal on every seed"
    if d.low > 0:
        return "higher"
    if d.high < 0:
        return "lower"
    return "not significant"


def ranked(means: dict[str, float], digits: int = 2) -> str:
    """``a (x) > b (y) = c (y)``: by decreasing value, ``=`` where equal to the digits shown."""
    order = sorted(means, key=lambda c: -means[c])
    text = f"{order[0]} ({means[order[0]]:.{digits}f})"
    for previous, c in zip(order, order[1:]):
        same = f"{means[previous]:.{digits}f}" == f"{means[c]:.{digits}f}"
        text += f" {'=' if same else '>'} {c} ({means[c]:.{digits}f})"
    return text
