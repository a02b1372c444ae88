"""Estimating a driver's transition matrix Q, online and offline, with uncertainty.

The estimate is Bayesian: each row of Q has a Dirichlet prior whose concentration comes
from a population profile (by default the paper's Q) times a strength, so that a row
never observed falls back to the population, not to a uniform row. The posterior mean
is the recursive frequency estimate Di Cairano et al. (IEEE TCST 2014) use on board,
``Q_i <- Q_i + (e_j - Q_i) / n_i`` after a transition i -> j, with the prior's
pseudo-counts added; per-row forgetting ``lambda`` discounts a row's past counts each
time the row is left again, so the estimate tracks a driver who changes.
"""

from dataclasses import dataclass

import numpy as np
from scipy.special import betaincinv

from drivermodel.chain import MarkovChain
from sim.validation import require

PRIOR_FLOOR = 1e-3
"""Pseudo-count added to every prior cell, so every posterior is a proper Dirichlet."""


@dataclass(frozen=True, eq=False)
class DirichletPrior:
    """Dirichlet concentrations, one row per state: ``strength * Q_population + floor``.

    Attributes
    ----------
    concentration : array (n, n)
    kind : str
        ``paper``, ``uniform`` or ``profile`` (how it was formed).
    strength : float
        Pseudo-observations per row.
    """

    concentration: np.ndarray
    kind: str
    strength: float

    @classmethod
    def from_matrix(cls, q: np.ndarray, strength: float, kind: str) -> "DirichletPrior":
        require(strength >= 0, "prior_strength", "a number >= 0", strength)
        return cls(strength * np.asarray(q, dtype=float) + PRIOR_FLOOR, kind, float(strength))

    @classmethod
    def uniform(cls, n: int, strength: float) -> "DirichletPrior":
        return cls.from_matrix(np.full((n, n), 1.0 / n), strength, "uniform")

    def to_json(self) -> dict:
        return {"kind": self.kind, "strength": self.strength, "floor": PRIOR_FLOOR,
                "matrix": ((self.concentration - PRIOR_FLOOR) / max(self.strength, 1e-300)).tolist()
                if self.strength > 0 else None}


def posterior_mean(counts: np.ndarray, prior: DirichletPrior) -> np.ndarray:
    """E[Q | counts]: each row's Dirichlet posterior mean."""
    alpha = counts + prior.concentration
    return alpha / alpha.sum(axis=1, keepdims=True)


def credible_intervals(counts: np.ndarray, prior: DirichletPrior, level: float = 0.95):
    """Intervals of each Q entry from its Beta marginal of the row's Dirichlet posterior.

    Equal-tailed where the marginal has an interior mode; one-sided where it is J-shaped
    (a parameter <= 1, as for a transition never seen), so that the interval starts at 0
    (or ends at 1) as the highest-density interval does and can hold a true zero.
    """
    alpha = counts + prior.concentration
    rest = alpha.sum(axis=1, keepdims=True) - alpha
    tail = (1.0 - level) / 2.0
    # The Beta(alpha, rest) quantile is the inverse regularised incomplete beta function
    # (scipy.stats.beta.ppf computes it so; scipy.special spares every planner process scipy.stats).
    lower = betaincinv(alpha, rest, tail)
    upper = betaincinv(alpha, rest, 1.0 - tail)
    at_zero, at_one = alpha <= 1.0, (rest <= 1.0) & ~(alpha <= 1.0)
    lower = np.where(at_zero, 0.0, np.where(at_one, betaincinv(alpha, rest, 1.0 - level), lower))
    upper = np.where(at_zero, betaincinv(alpha, rest, level), np.where(at_one, 1.0, upper))
    return lower, upper


@dataclass(frozen=True)
class LearningConfig:
    """Online estimation of the driver's chain while advising (docs/design.md §2, step 5).

    Attributes
    ----------
    enabled : bool
        Re-plan every step with the current estimate Q-hat.
    prior_strength : float
        Pseudo-observations per row of the population prior (the controller's model).
    forgetting : float
        lambda of :class:`TransitionEstimator`.
    """

    enabled: bool = False
    prior_strength: float = 10.0
    forgetting: float = 1.0

    def __post_init__(self):
        require(self.prior_strength >= 0, "prior_strength", "a number >= 0", self.prior_strength)
        require(0.0 < self.forgetting <= 1.0, "forgetting", "a number in (0, 1]", self.forgetting)


class TransitionEstimator:
    """Online estimate of Q from a stream of error bins.

    Parameters
    ----------
    prior : DirichletPrior
    forgetting : float
        lambda in (0, 1]: each time row i gains a transition, its earlier counts are
        multiplied by lambda (1 keeps everything; 0.98 remembers about 50 transitions).
    """

    def __init__(self, prior: DirichletPrior, forgetting: float = 1.0):
        require(0.0 < forgetting <= 1.0, "forgetting", "a number in (0, 1]", forgetting)
        self.prior, self.forgetting = prior, forgetting
        n = prior.concentration.shape[0]
        self.counts = np.zeros((n, n))
        self.samples = 0
        self._previous: int | None = None

    def update(self, bin_index: int) -> None:
        """Record the next measured error bin (O(|W|))."""
        if self._previous is not None:
            row = self.counts[self._previous]
            if self.forgetting < 1.0:
                row *= self.forgetting
            row[bin_index] += 1.0
        self._previous = int(bin_index)
        self.samples += 1

    def end_run(self) -> None:
        """The next bin starts a new run: no transition is counted across the break."""
        self._previous = None

    @property
    def transition(self) -> np.ndarray:
        """Q-hat, the posterior mean."""
        return posterior_mean(self.counts, self.prior)

    def chain(self) -> MarkovChain:
        return MarkovChain(self.transition)

    def intervals(self, level: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
        return credible_intervals(self.counts, self.prior, level)
