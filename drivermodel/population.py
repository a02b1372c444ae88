"""Populations of synthetic Markov drivers for studies: many drivers, each different, all seeded."""

import numpy as np

from drivermodel.chain import MarkovChain

POPULATION_STREAM = 4


def draw_chains(count: int, seed: int, population: MarkovChain, concentration: float = 50.0) -> list[MarkovChain]:
    """``count`` Markov drivers scattered around a population chain.

    Each row is drawn from a Dirichlet centred on the population's row; ``concentration``
    sets how alike the drivers are (larger is more alike).
    """
    rng = np.random.default_rng([seed, POPULATION_STREAM, 2])
    base = population.transition * concentration + 1e-3
    return [MarkovChain(np.vstack([rng.dirichlet(row) for row in base])) for _ in range(count)]
