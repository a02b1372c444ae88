"""Synthetic drivers: seeded stand-ins for humans in headless studies and tests.

Each is a :class:`sim.protocols.Driver`. Their random streams come from the episode
seed and the vehicle's index only, so every controller faces the same errors for the
same seed (common random numbers).
"""

from dataclasses import dataclass

import numpy as np

from drivermodel.bins import ErrorBins
from drivermodel.chain import MarkovChain
from drivermodel.human import HumanDriver, HumanDriverConfig
from drivermodel.profile import load_profile
from sim.validation import InvalidField, require

DRIVER_STREAM = 2
"""Stream identifier of drivers in the episode seed (lights use 1)."""

PAPER_BINS_SCENARIO_1 = (-0.3, -0.15, 0.0, 0.15, 0.3)
PAPER_BINS_SCENARIO_2 = (-0.5, -0.2, 0.0, 0.2, 0.5)
PAPER_TRANSITION = (
    (0.10, 0.30, 0.45, 0.10, 0.05),
    (0.05, 0.25, 0.45, 0.20, 0.05),
    (0.01, 0.10, 0.78, 0.10, 0.01),
    (0.05, 0.15, 0.45, 0.25, 0.10),
    (0.05, 0.15, 0.45, 0.30, 0.05),
)
"""The paper's transition matrix Q (its Eq. 8), used in both of its scenarios."""


def driver_rng(seed: int, vehicle: int) -> np.random.Generator:
    """The random stream of vehicle ``vehicle``'s driver in episode ``seed``."""
    return np.random.default_rng([seed, DRIVER_STREAM, vehicle])


class PerfectDriver:
    """Applies the advice exactly (omega = 0): the paper's ideal case."""

    def applied_control(self, step: int, advised_mps2: float, speed_mps: float) -> float:
        return advised_mps2

    def future_errors_mps2(self, step: int, count: int) -> np.ndarray:
        return np.zeros(count)


class MarkovDriver:
    """The paper's driver: an additive error whose bin follows a Markov chain.

    The continuous error is uniform within the bin of the chain's state (docs/design.md §3.6).
    The whole error sequence is drawn up front, so it is the same whatever the advice,
    and an oracle can read the errors ahead.

    Parameters
    ----------
    chain : MarkovChain
    bins : ErrorBins
    steps : int
        How many errors to draw; reading past the end repeats the last one.
    rng : numpy.random.Generator
    initial_bin : int, optional
        The chain's state at step 0; default the zero-error bin.
    """

    def __init__(self, chain: MarkovChain, bins: ErrorBins, steps: int, rng: np.random.Generator,
                 initial_bin: int | None = None):
        start = bins.zero_bin if initial_bin is None else initial_bin
        self.states = chain.simulate(steps, rng, start=start)
        self.errors_mps2 = bins.sample_within(self.states, rng)

    def applied_control(self, step: int, advised_mps2: float, speed_mps: float) -> float:
        return advised_mps2 + float(self.errors_mps2[min(step, self.errors_mps2.size - 1)])

    def future_errors_mps2(self, step: int, count: int) -> np.ndarray:
        idx = np.minimum(np.arange(step, step + count), self.errors_mps2.size - 1)
        return self.errors_mps2[idx]


@dataclass(frozen=True)
class DriverConfig:
    """Which synthetic driver a scenario uses, and its parameters.

    Attributes
    ----------
    kind : str
        ``"perfect"``, ``"markov"`` or ``"human"``.
    profile : str
        A driver profile (shipped name or JSON file) giving the Markov driver's bins and
        chain; when empty, ``bins_mps2`` and ``transition`` do.
    bins_mps2 : tuple of float
        The error values W of the Markov driver.
    transition : tuple of tuple of float
        Its transition matrix Q over those bins.
    initial_bin : int
        The chain's state at the first step; -1 means the zero-error bin.
    human : HumanDriverConfig
        Parameters of the ``human`` driver. A controller facing a human plans with the
        bins and chain above (or ``profile``), which then model, not generate, the errors.
    """

    kind: str = "markov"
    profile: str = ""
    bins_mps2: tuple[float, ...] = PAPER_BINS_SCENARIO_1
    transition: tuple[tuple[float, ...], ...] = PAPER_TRANSITION
    initial_bin: int = -1
    human: HumanDriverConfig = HumanDriverConfig()

    def __post_init__(self):
        require(self.kind in DRIVER_KINDS, "kind", "one of " + ", ".join(DRIVER_KINDS), self.kind)
        bins = renamed_field(ErrorBins, "bins_mps2", np.asarray(self.bins_mps2, dtype=float))
        chain = renamed_field(MarkovChain, "transition", _matrix(self.transition))
        require(chain.size == bins.size, "transition", f"a {bins.size}x{bins.size} matrix to match the bins",
                list(chain.transition.shape))
        require(-1 <= self.initial_bin < bins.size, "initial_bin", f"-1 or a bin index below {bins.size}",
                self.initial_bin)

    def model(self) -> tuple[ErrorBins, MarkovChain]:
        """The Markov driver's bins and chain (from its profile, if it names one).

        Raises
        ------
        ProfileError
            If the profile cannot be read.
        """
        if self.profile:
            profile = load_profile(self.profile)
            return profile.bins, profile.chain
        return ErrorBins(np.asarray(self.bins_mps2, dtype=float)), MarkovChain(np.asarray(self.transition, float))


DRIVER_KINDS = ("perfect", "markov", "human")


def renamed_field(model, field: str, value):
    """``model(value)``, reporting an invalid value under the configuration's field name."""
    try:
        return model(value)
    except InvalidField as exc:
        raise InvalidField(field, exc.expected, exc.got) from None


def _matrix(rows) -> np.ndarray:
    """Rows as a float matrix; ragged rows become a 1-d object the chain rejects as not square."""
    try:
        return np.asarray(rows, dtype=float)
    except ValueError:
        return np.zeros((0,))


def make_driver(config: DriverConfig, vehicle: int, seed: int, steps: int, step_s: float):
    """The synthetic driver of vehicle ``vehicle`` (1 = leader) in episode ``seed``.

    ``steps`` is how many errors a Markov driver draws ahead; ``step_s`` how often it is asked.
    """
    if config.kind == "perfect":
        return PerfectDriver()
    if config.kind == "human":
        return HumanDriver(config.human, step_s, driver_rng(seed, vehicle))
    bins, chain = config.model()
    if config.initial_bin >= bins.size:
        raise ValueError(f"initial_bin {config.initial_bin} does not exist in the {bins.size} bins of the driver")
    initial = None if config.initial_bin < 0 else config.initial_bin
    return MarkovDriver(chain, bins, steps, driver_rng(seed, vehicle), initial)
