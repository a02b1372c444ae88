"""The small protocols through which controllers and drivers plug into the episode loop."""

from typing import Protocol, runtime_checkable

import numpy as np

from sim.messages import Advice, Observation


class Controller(Protocol):
    """Turns what a vehicle observes into advice. One instance serves one vehicle."""

    def advise(self, observation: Observation) -> Advice:
        """The advised control for this step, with its plan."""


class Driver(Protocol):
    """Turns advice into the control the driver actually applies. One instance per vehicle."""

    def applied_control(self, step: int, advised_mps2: float, speed_mps: float) -> float:
        """u^f(k) = u(k) + omega(k), before the vehicle clips it to its bounds."""


@runtime_checkable
class ErrorForecast(Protocol):
    """A driver whose future errors are fixed in advance (for the oracle controller)."""

    def future_errors_mps2(self, step: int, count: int) -> np.ndarray:
        """The errors omega(step), ..., omega(step + count - 1) this driver will make."""
