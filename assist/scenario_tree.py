"""Scenario trees of the driver's future errors (the paper's Section III-B).

A scenario is a path of M future error bins after the root, the last measured bin.
Its probability is the product of the Markov chain's entries along the path, starting
from the root. Three ways to choose the paths:

* :meth:`ScenarioTree.sampled`: the paper's Algorithm 1. Draw ``n_max`` paths, keep
  those with probability >= ``p_th``, merge duplicates.
* :meth:`ScenarioTree.most_probable`: the K most probable paths, exactly, by a k-best
  Viterbi recursion (no sampling noise; the most probability for its size).
* :meth:`ScenarioTree.monte_carlo`: ``n_max`` paths drawn from the chain, duplicates
  merged, each weighted by how often it was drawn: an unbiased sample of the expectation.
  Algorithm 1 instead weights the drawn paths by their probabilities once more, although
  drawing already chose them in proportion to it, and drops the unlikely ones; for a
  diffuse chain (a driver whose errors vary) that keeps a few sticky paths that cover a
  sliver of the probability and misrepresent the driver.
* :meth:`ScenarioTree.full`: every one of the |W|^M paths (for validation at small M).

The MPC weighs the kept paths by :attr:`ScenarioTree.weights`: normalised probabilities,
or normalised draw counts for ``monte_carlo``.
"""

import itertools
from dataclasses import dataclass

import numpy as np

from drivermodel.chain import MarkovChain
from sim.validation import require

TREE_METHODS = ("sampled", "most_probable", "monte_carlo", "full")

MAX_HORIZON_STEPS = 200
"""Longest tree (and MPC) horizon M, in steps.

Measured on the paper's Q at M = 200 and the largest trees (:data:`MAX_TREE_PATHS`),
each in about a second; ``sampled`` at M = 1000 and 10,000 draws already takes 6 s and
0.43 GB.
"""
MAX_TREE_PATHS = 10_000
"""Most paths a tree may draw (``n_max``) or keep (``k``); an SMPC plans with at most its
largest capacity (64 by default) of them anyway."""
FULL_TREE_PATHS = 2_000_000
"""Most paths of a ``full`` tree (|W|^M)."""


@dataclass(frozen=True)
class TreeConfig:
    """How the SMPC builds its scenario tree.

    Attributes
    ----------
    method : str
        ``sampled`` (the paper's Algorithm 1), ``most_probable``, ``monte_carlo`` or ``full``.
    n_max : int
        N_max of Algorithm 1 (and of ``monte_carlo``): paths drawn.
    p_th : float
        p_th of Algorithm 1: paths less probable than this are dropped.
    k : int
        Number of paths of ``most_probable``.
    """

    method: str = "sampled"
    n_max: int = 50
    p_th: float = 1e-4
    k: int = 20

    def __post_init__(self):
        require(self.method in TREE_METHODS, "method", "one of " + ", ".join(TREE_METHODS), self.method)
        require(1 <= self.n_max <= MAX_TREE_PATHS, "n_max", f"an integer in 1..{MAX_TREE_PATHS}", self.n_max)
        require(0.0 <= self.p_th < 1.0, "p_th", "a number in [0, 1)", self.p_th)
        require(1 <= self.k <= MAX_TREE_PATHS, "k", f"an integer in 1..{MAX_TREE_PATHS}", self.k)


@dataclass(frozen=True, eq=False)
class ScenarioTree:
    """A set of distinct error-bin paths after a root, with their probabilities.

    Attributes
    ----------
    root : int
        The last measured error bin.
    bins : array of int, shape (K, M)
        Bin of each path at each future step.
    probabilities : array, shape (K,)
        Unnormalised path probabilities: products of Q entries from the root.
    method : str
    draws : array, shape (K,), optional
        How often each path was drawn (``monte_carlo``); the weights follow the draws.
    """

    root: int
    bins: np.ndarray
    probabilities: np.ndarray
    method: str
    draws: np.ndarray | None = None

    @property
    def size(self) -> int:
        return int(self.bins.shape[0])

    @property
    def covered_probability(self) -> float:
        """Probability mass of the kept paths (they are distinct, so at most 1)."""
        return float(self.probabilities.sum())

    @property
    def weights(self) -> np.ndarray:
        """What the MPC weighs each path by: the share of draws, or of probability, in the kept set."""
        if self.draws is not None:
            return self.draws / self.draws.sum()
        return self.probabilities / self.probabilities.sum()

    def errors(self, values_mps2) -> np.ndarray:
        """Each path's error values, shape (K, M)."""
        return np.asarray(values_mps2, dtype=float)[self.bins]

    def most_probable_path(self) -> np.ndarray:
        return self.bins[int(np.argmax(self.probabilities))]

    @classmethod
    def sampled(cls, chain: MarkovChain, root: int, horizon: int, n_max: int, p_th: float,
                rng: np.random.Generator) -> "ScenarioTree":
        """The paper's Algorithm 1, with duplicate paths merged.

        If no drawn path reaches ``p_th``, the most probable drawn path is kept, so the
        controller always has a scenario.
        """
        paths, prob, counts = _draw(chain, root, horizon, n_max, rng)
        keep = prob >= p_th
        if not keep.any():
            keep = prob == prob.max()
        return cls(root, paths[keep], prob[keep], "sampled")

    @classmethod
    def monte_carlo(cls, chain: MarkovChain, root: int, horizon: int, n_max: int,
                    rng: np.random.Generator) -> "ScenarioTree":
        """``n_max`` paths drawn from the chain, merged, weighted by their draw counts."""
        paths, prob, counts = _draw(chain, root, horizon, n_max, rng)
        return cls(root, paths, prob, "monte_carlo", counts.astype(float))

    @classmethod
    def most_probable(cls, chain: MarkovChain, root: int, horizon: int, k: int) -> "ScenarioTree":
        """The ``k`` most probable paths, exactly, by a k-best Viterbi recursion.

        The ``k`` most probable paths that are in bin ``s`` after ``t`` steps extend the
        ``k`` most probable paths in some bin after ``t - 1`` steps: any other prefix
        could be swapped for a more probable one with the same suffix. So keeping ``k``
        prefixes per bin and step is exact, in time O(M |W|^2 k) and memory O(M |W| k)
        whatever the chain. (A best-first search is exact too, but on a diffuse chain
        it expands nearly every prefix: hours for the paper's Q at M = 50.)
        Paths of probability zero are never kept, so fewer than ``k`` may come back.
        """
        n = chain.size
        with np.errstate(divide="ignore"):
            cost = -np.log(chain.transition)
        best = np.full((n, k), np.inf)  # best[s, j]: cost of the j-th best prefix now in bin s
        best[:, 0] = cost[root]
        came_from = np.zeros((horizon, n, k), dtype=np.int64)  # flat index (bin * k + rank) of the prefix
        for t in range(1, horizon):
            candidates = (best[:, None, :] + cost[:, :, None]).transpose(1, 0, 2).reshape(n, n * k)
            kept = np.argpartition(candidates, k - 1, axis=1)[:, :k]
            kept = np.take_along_axis(kept, np.argsort(np.take_along_axis(candidates, kept, axis=1), axis=1,
                                                       kind="stable"), axis=1)
            best = np.take_along_axis(candidates, kept, axis=1)
            came_from[t] = kept
        final = best.reshape(-1)
        chosen = np.argsort(final, kind="stable")[:k]
        chosen = chosen[np.isfinite(final[chosen])]
        paths = np.empty((chosen.size, horizon), dtype=np.int64)
        flat = chosen
        for t in range(horizon - 1, -1, -1):
            paths[:, t] = flat // k
            flat = came_from[t].reshape(-1)[flat]
        return cls(root, paths, np.exp(-final[chosen]), "most_probable")

    @classmethod
    def full(cls, chain: MarkovChain, root: int, horizon: int) -> "ScenarioTree":
        """Every path (|W|^M of them), including those of probability zero."""
        paths = np.array(list(itertools.product(range(chain.size), repeat=horizon)), dtype=np.int64)
        previous = np.column_stack([np.full(len(paths), root), paths[:, :-1]])
        prob = chain.transition[previous, paths].prod(axis=1)
        return cls(root, paths, prob, "full")

    @classmethod
    def build(cls, config: TreeConfig, chain: MarkovChain, root: int, horizon: int,
              rng: np.random.Generator | None = None) -> "ScenarioTree":
        """The tree ``config`` asks for (``rng`` is needed by ``sampled``)."""
        if config.method == "sampled":
            return cls.sampled(chain, root, horizon, config.n_max, config.p_th, rng)
        if config.method == "most_probable":
            return cls.most_probable(chain, root, horizon, config.k)
        if config.method == "monte_carlo":
            return cls.monte_carlo(chain, root, horizon, config.n_max, rng)
        return cls.full(chain, root, horizon)


def _draw(chain: MarkovChain, root: int, horizon: int, n: int, rng: np.random.Generator):
    """``n`` paths of the chain from ``root``: the distinct paths, their probabilities and draw counts."""
    q = chain.transition
    cumulative = np.cumsum(q, axis=1)
    cumulative[:, -1] = 1.0
    paths = np.empty((n, horizon), dtype=np.int64)
    prob = np.ones(n)
    state = np.full(n, root, dtype=np.int64)
    uniforms = 1.0 - rng.random((horizon, n))  # in (0, 1]: never picks a zero-probability bin
    for t in range(horizon):
        nxt = (uniforms[t][:, None] > cumulative[state]).sum(axis=1)
        prob *= q[state, nxt]
        paths[:, t] = state = nxt
    unique, first, counts = np.unique(paths, axis=0, return_index=True, return_counts=True)
    return unique, prob[first], counts
