"""How fast the offline estimate of Q converges, and whether its 95% intervals cover.

For each chain (the paper's Q, a sticky chain, an overshooting one) and sample size n,
over RUNS simulated sequences started from the stationary distribution: the mean and
90th percentile of the max-row total variation between Q-hat (posterior mean) and the
truth, and the share of the 25 cells whose 95% interval holds the true entry.

Run: python bench/estimation.py [--runs 200]
Reference (an independent simulation, a sticky 5x5 chain): max-row TV about 0.08 at
1,200 samples and 0.05 at about 2,700.
"""

import argparse

import numpy as np

from drivermodel.chain import MarkovChain
from drivermodel.estimation import DirichletPrior, credible_intervals, posterior_mean
from drivermodel.synthetic import PAPER_TRANSITION

SIZES = (300, 600, 1200, 2400, 20000)


def sticky(n: int = 5, stay: float = 0.8) -> np.ndarray:
    q = np.zeros((n, n))
    for a in range(n):
        neighbours = [b for b in (a - 1, a + 1) if 0 <= b < n]
        q[a, a] = stay
        for b in neighbours:
            q[a, b] = (1 - stay) / len(neighbours)
    return q


OVERSHOOT = np.array([[0.02, 0.05, 0.18, 0.40, 0.35], [0.03, 0.07, 0.30, 0.40, 0.20], [0.10, 0.20, 0.40, 0.20, 0.10],
                      [0.20, 0.40, 0.30, 0.07, 0.03], [0.35, 0.40, 0.18, 0.05, 0.02]])
def sticky_dense(n: int = 5, stay: float = 0.7) -> np.ndarray:
    q = np.full((n, n), (1 - stay) / (n - 1))
    np.fill_diagonal(q, stay)
    return q


CHAINS = {"paper": np.array(PAPER_TRANSITION), "sticky, band": sticky(), "sticky, dense": sticky_dense(),
          "overshoot": OVERSHOOT}


def prefix_counts(paths: np.ndarray, n: int, size: int) -> np.ndarray:
    """Transition counts of the first ``n`` samples of every path, shape (runs, size, size)."""
    runs = paths.shape[0]
    index = paths[:, : n - 1] * size + paths[:, 1:n]
    counts = np.zeros((runs, size * size))
    np.add.at(counts, (np.repeat(np.arange(runs), n - 1), index.ravel()), 1.0)
    return counts.reshape(runs, size, size)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    args = parser.parse_args()
    print(f"{'chain':<14}{'prior':<16}{'n':>7}{'TV mean':>9}{'TV p90':>8}{'coverage':>10}")
    for c, (name, q) in enumerate(CHAINS.items()):
        chain = MarkovChain(q)
        paths = chain.simulate_runs(args.runs, max(SIZES), seed=[7, c])
        for prior_name, prior in (("uniform, 1/row", DirichletPrior.uniform(5, 1.0)),
                                  ("paper, 10/row", DirichletPrior.from_matrix(np.array(PAPER_TRANSITION), 10, "paper"))):
            for n in SIZES:
                tv, covered = [], []
                for counts in prefix_counts(paths, n, 5):
                    estimate = posterior_mean(counts, prior)
                    lower, upper = credible_intervals(counts, prior)
                    tv.append(0.5 * np.abs(estimate - q).sum(axis=1).max())
                    covered.append(np.mean((lower <= q) & (q <= upper)))
                print(f"{name:<14}{prior_name:<16}{n:>7}{np.mean(tv):>9.3f}{np.percentile(tv, 90):>8.3f}"
                      f"{np.mean(covered):>10.3f}")


if __name__ == "__main__":
    main()
