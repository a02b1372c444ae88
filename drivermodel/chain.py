"""The driver's error as a Markov chain over the bins W (Eq. 5)."""

from dataclasses import dataclass

import numpy as np

from sim.validation import require

ROW_SUM_TOLERANCE = 1e-6


@dataclass(frozen=True, eq=False)
class MarkovChain:
    """A finite Markov chain with transition matrix Q, Q[a, b] = P(next = b | now = a).

    Validated on construction: square, entries in [0, 1], rows summing to 1 within 1e-6.
    """

    transition: np.ndarray

    def __post_init__(self):
        q = np.asarray(self.transition, dtype=float)
        require(q.ndim == 2 and q.shape[0] == q.shape[1] and q.shape[0] >= 1, "Q",
                "a square matrix (a list of equal-length rows)", list(q.shape))
        require(bool(np.all(np.isfinite(q))), "Q", "finite numbers (no NaN or inf)")
        require(bool(np.all((q >= 0) & (q <= 1))), "Q", "entries in [0, 1]")
        sums = q.sum(axis=1)
        bad = np.flatnonzero(np.abs(sums - 1.0) > ROW_SUM_TOLERANCE)
        require(bad.size == 0, "Q", f"rows summing to 1 within {ROW_SUM_TOLERANCE:g}",
                {f"row {int(r)}": float(sums[r]) for r in bad[:3]})
        object.__setattr__(self, "transition", q)

    @property
    def size(self) -> int:
        return int(self.transition.shape[0])

    def stationary(self) -> np.ndarray:
        """A stationary distribution pi = pi Q (the unique one for an irreducible chain)."""
        q = self.transition
        a = np.vstack([q.T - np.eye(self.size), np.ones(self.size)])
        b = np.zeros(self.size + 1)
        b[-1] = 1.0
        pi, *_ = np.linalg.lstsq(a, b, rcond=None)
        pi = np.clip(pi, 0.0, None)
        return pi / pi.sum()

    def distribution_after(self, start, steps: int) -> np.ndarray:
        """Distribution after ``steps`` transitions from ``start`` (a state or a distribution)."""
        p = self._as_distribution(start)
        return p @ np.linalg.matrix_power(self.transition, steps)

    def state_distributions(self, root: int, steps: int) -> np.ndarray:
        """Distributions of the state 1, ..., ``steps`` transitions after ``root``, one per row."""
        out = np.empty((steps, self.size))
        p = self._as_distribution(root)
        for t in range(steps):
            p = p @ self.transition
            out[t] = p
        return out

    def expected_path(self, root: int, steps: int, values) -> np.ndarray:
        """E[value(state_t) | state_0 = root] for t = 1, ..., ``steps``."""
        return self.state_distributions(root, steps) @ np.asarray(values, dtype=float)

    def simulate(self, steps: int, seed, start: int | None = None) -> np.ndarray:
        """A sample path of ``steps`` states; the first is ``start`` (default: drawn from pi).

        ``seed`` is anything :func:`numpy.random.default_rng` accepts, or a Generator.
        """
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        cumulative = np.cumsum(self.transition, axis=1)
        cumulative[:, -1] = 1.0
        states = np.empty(steps, dtype=np.int64)
        if steps == 0:
            return states
        state = int(rng.choice(self.size, p=self.stationary())) if start is None else int(start)
        uniforms = rng.random(steps)
        for t in range(steps):
            states[t] = state
            state = int(np.searchsorted(cumulative[state], uniforms[t], side="right"))
        return states

    def simulate_runs(self, runs: int, steps: int, seed, start: int | None = None) -> np.ndarray:
        """``runs`` independent sample paths at once, shape (runs, steps); starts drawn from pi by default."""
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        cumulative = np.cumsum(self.transition, axis=1)
        cumulative[:, -1] = 1.0
        states = np.empty((runs, steps), dtype=np.int64)
        state = rng.choice(self.size, size=runs, p=self.stationary()) if start is None else np.full(runs, start)
        for t in range(steps):
            states[:, t] = state
            u = 1.0 - rng.random(runs)  # in (0, 1]
            state = (u[:, None] > cumulative[state]).sum(axis=1)
        return states

    def log_likelihood(self, states) -> float:
        """Log-probability of the transitions in a state sequence (given its first state)."""
        s = np.asarray(states, dtype=np.int64)
        if s.size < 2:
            return 0.0
        with np.errstate(divide="ignore"):
            return float(np.sum(np.log(self.transition[s[:-1], s[1:]])))

    def _as_distribution(self, start) -> np.ndarray:
        if np.ndim(start) == 0:
            p = np.zeros(self.size)
            p[int(start)] = 1.0
            return p
        return np.asarray(start, dtype=float)
