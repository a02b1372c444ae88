"""Discretisation of the driver's tracking error into the bins W of Eq. 5."""

from dataclasses import dataclass

import numpy as np

from sim.validation import require


@dataclass(frozen=True, eq=False)
class ErrorBins:
    """The error values W and the bins around them, in m/s^2.

    Bins are split at the midpoints between values and limited to the first and last
    value (docs/design.md §3.6): for W = [-0.3, -0.15, 0, 0.15, 0.3] the edges are
    [-0.3, -0.225, -0.075, 0.075, 0.225, 0.3].
    """

    values_mps2: np.ndarray

    def __post_init__(self):
        values = np.asarray(self.values_mps2, dtype=float)
        require(values.ndim == 1 and values.size >= 2, "bins", "a list of at least two values", values.tolist())
        require(bool(np.all(np.isfinite(values))), "bins", "finite numbers", values.tolist())
        require(bool(np.all(np.diff(values) > 0)), "bins", "strictly increasing values", values.tolist())
        object.__setattr__(self, "values_mps2", values)

    @property
    def size(self) -> int:
        return int(self.values_mps2.size)

    @property
    def edges_mps2(self) -> np.ndarray:
        """Bin edges: the outer values, and the midpoints between neighbours."""
        v = self.values_mps2
        return np.concatenate(([v[0]], (v[:-1] + v[1:]) / 2.0, [v[-1]]))

    def bin_of(self, error_mps2):
        """Index of the bin holding each error; errors beyond the range go to the end bins."""
        inner = self.edges_mps2[1:-1]
        return np.searchsorted(inner, error_mps2, side="right")

    def out_of_range(self, error_mps2) -> np.ndarray:
        """Which errors lie outside ``[W_first, W_last]`` (they are put in an end bin)."""
        e = np.asarray(error_mps2, dtype=float)
        return (e < self.values_mps2[0]) | (e > self.values_mps2[-1])

    def sample_within(self, bins, rng: np.random.Generator) -> np.ndarray:
        """A continuous error drawn uniformly within each given bin."""
        edges = self.edges_mps2
        bins = np.asarray(bins)
        return rng.uniform(edges[bins], edges[bins + 1])

    @property
    def zero_bin(self) -> int:
        """The bin of zero error (the one holding 0, or the nearest)."""
        return int(np.argmin(np.abs(self.values_mps2)))

    @classmethod
    def from_quantiles(cls, errors_mps2, k: int) -> "ErrorBins":
        """K bins of about equal mass: the values are the errors' (i + 1/2)/K quantiles."""
        values = np.quantile(np.asarray(errors_mps2, dtype=float), (np.arange(k) + 0.5) / k)
        return cls(values)
