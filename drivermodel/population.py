"""Populations of synthetic drivers for studies: many drivers, each different, all seeded."""

import numpy as np

from drivermodel.chain import MarkovChain
from drivermodel.human import HUMAN_RANGES, HumanDriverConfig

POPULATION_STREAM = 4


def draw_humans(count: int, seed: int) -> list[HumanDriverConfig]:
    """``count`` human drivers with parameters drawn uniformly from the literature ranges."""
    rng = np.random.default_rng([seed, POPULATION_STREAM, 1])
    return [HumanDriverConfig(**{name: float(rng.uniform(lo, hi)) for name, (lo, hi) in HUMAN_RANGES.items()})
            for _ in range(count)]


def draw_chains(count: int, seed: int, population: MarkovChain, concentration: float = 50.0) -> list[MarkovChain]:
    """``count`` Markov drivers scattered around a population chain.

    Each row is drawn from a Dirichlet centred on the population's row; ``concentration``
    sets how alike the drivers are (larger is more alike).
    """
    rng = np.random.default_rng([seed, POPULATION_STREAM, 2])
    base = population.transition * concentration + 1e-3
    return [MarkovChain(np.vstack([rng.dirichlet(row) for row in base])) for _ in range(count)]
