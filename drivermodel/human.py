"""A synthetic human: reaction delay, a first-order lag, and correlated noise.

The driver sees the advised acceleration ``delay_s`` late, moves the pedal towards it
with time constant ``lag_s``, and adds Ornstein-Uhlenbeck noise of stationary standard
deviation ``noise_mps2`` and correlation time ``correlation_s``, plus an optional bias.
Its errors depend on how the advice changes, so they are deliberately not exactly
Markov: a test of the controllers' robustness to a wrong driver model.

Literature ranges: delay 0.5-1.5 s, lag 0.5-1 s, noise 0.1-0.2 m/s^2, correlation
1-5 s (:data:`HUMAN_RANGES`).
"""

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from sim.validation import require_non_negative, require_positive

HUMAN_RANGES = {"delay_s": (0.5, 1.5), "lag_s": (0.5, 1.0), "noise_mps2": (0.1, 0.2), "correlation_s": (1.0, 5.0)}


@dataclass(frozen=True)
class HumanDriverConfig:
    """Parameters of :class:`HumanDriver` (defaults: the middle of the literature ranges)."""

    delay_s: float = 1.0
    lag_s: float = 0.75
    noise_mps2: float = 0.15
    correlation_s: float = 3.0
    bias_mps2: float = 0.0

    def __post_init__(self):
        require_non_negative(self, "delay_s", "noise_mps2")
        require_positive(self, "lag_s", "correlation_s")


class HumanDriver:
    """A :class:`sim.protocols.Driver` that follows advice like a person.

    Parameters
    ----------
    config : HumanDriverConfig
    step_s : float
        How often :meth:`applied_control` is called (the control step, or a frame).
    rng : numpy.random.Generator
    """

    def __init__(self, config: HumanDriverConfig, step_s: float, rng: np.random.Generator):
        self.config, self.step_s, self.rng = config, step_s, rng
        self._seen = deque(maxlen=max(0, round(config.delay_s / step_s)) + 1)
        self._pedal: float | None = None
        self._lag_gain = 1.0 - math.exp(-step_s / config.lag_s)
        self._noise_decay = math.exp(-step_s / config.correlation_s)
        self._noise_kick = config.noise_mps2 * math.sqrt(1.0 - self._noise_decay ** 2)
        self._noise = float(rng.normal(0.0, config.noise_mps2))

    def applied_control(self, step: int, advised_mps2: float, speed_mps: float) -> float:
        self._seen.append(advised_mps2)
        perceived = self._seen[0]  # the advice of delay_s ago (the first advice until then)
        self._pedal = perceived if self._pedal is None else self._pedal + self._lag_gain * (perceived - self._pedal)
        self._noise = self._noise * self._noise_decay + self._noise_kick * float(self.rng.normal())
        return self._pedal + self._noise + self.config.bias_mps2
