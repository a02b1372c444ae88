"""A small known signal on the drawn marker, for identifying a participant in closed loop (docs/design.md §11.8).

Advice feeds back on the participant's speed, and the speed on the advice: fitting a
model to advice and response alone is biased (Forssell & Ljung, Automatica 1999). A
known external signal, uncorrelated with the participant's noise, makes it consistent.
:class:`Multisine` is that signal: a few sines on separate lines of one period, between
0.02 and 0.3 Hz (below the ~0.3 Hz a tracker follows, above the drift of a block), zero
mean over the period, its peak held below the band's half-width so that the marker stays
inside the band it is drawn in (Abbink et al., IEEE SMC-B 2011, excite car following
with such multisines on separate frequencies).
"""

import math
from dataclasses import dataclass

import numpy as np

from sim.validation import require

PERIOD_S = 40.0
"""The multisine's period: its lines are odd multiples of 1 / 40 s = 0.025 Hz, so that a
120 s practice block holds three whole periods."""
LINES_HZ = (0.025, 0.075, 0.125, 0.175, 0.225, 0.275)
"""The default lines: odd multiples of 1 / :data:`PERIOD_S`, none a harmonic of another's
second order, all within [0.02, 0.3] Hz."""
FREQUENCY_RANGE_HZ = (0.02, 0.3)
MAX_PEAK_MPS = 0.8
"""The largest peak: below the followable band's 3 km/h half-width floor (0.83 m/s,
``study.lab.preview.MIN_HALF_BAND_KMH``), so the marker never leaves its band."""


@dataclass(frozen=True)
class Multisine:
    """A zero-mean multisine with seeded random phases, each line's amplitude in proportion to its frequency.

    Equal amplitudes put most of the marker's motion at the lowest lines, where a lag and a
    delay look alike (both only shift the phase, by about omega (lag + delay)); amplitudes
    in proportion to frequency give the marker's rate equal lines and the high lines,
    where the lag also lowers the gain, their weight. With the instrumental-variable
    estimate tried first that mattered (lag errors of up to 60% with equal amplitudes);
    with the prediction-error method used (:mod:`drivermodel.tracking`) both recover the
    lag of 12 practice blocks within 30% (docs/findings.md).

    Attributes
    ----------
    peak_mps : float
        Its largest absolute value over a period (m/s), in (0, :data:`MAX_PEAK_MPS`].
    seed : int
        Seeds the phases (``default_rng([seed, 31])``), so a block's signal is known.
    lines_hz : tuple of float
        Multiples of 1 / :data:`PERIOD_S` within :data:`FREQUENCY_RANGE_HZ`.
    """

    peak_mps: float
    seed: int = 0
    lines_hz: tuple[float, ...] = LINES_HZ

    def __post_init__(self):
        require(0 < self.peak_mps <= MAX_PEAK_MPS, "peak_mps", f"a speed in (0, {MAX_PEAK_MPS}] m/s", self.peak_mps)
        low, high = FREQUENCY_RANGE_HZ
        on_grid = all(abs(f * PERIOD_S - round(f * PERIOD_S)) < 1e-9 for f in self.lines_hz)
        require(len(self.lines_hz) >= 1 and on_grid and all(low <= f <= high for f in self.lines_hz), "lines_hz",
                f"multiples of {1 / PERIOD_S:g} Hz within [{low}, {high}] Hz", self.lines_hz)
        object.__setattr__(self, "_phases", np.random.default_rng([self.seed, 31]).uniform(0, 2 * math.pi,
                                                                                         len(self.lines_hz)))
        grid = np.arange(0.0, PERIOD_S, 0.01)
        object.__setattr__(self, "_scale", self.peak_mps / float(np.max(np.abs(self._unit(grid)))))

    def _unit(self, time_s):
        t = np.asarray(time_s, dtype=float)[..., None]
        lines = np.asarray(self.lines_hz)
        return np.sum(lines * np.sin(2 * math.pi * lines * t + self._phases), axis=-1)

    def value_at(self, time_s) -> float | np.ndarray:
        """The signal at ``time_s`` (s since the block's start; scalar or array), in m/s."""
        value = self._scale * self._unit(time_s)
        return float(value) if np.ndim(value) == 0 else value

    def describe(self) -> dict:
        """The signal as a sidecar records it (enough to rebuild it)."""
        return {"kind": "multisine", "peak_mps": self.peak_mps, "seed": int(self.seed),
                "lines_hz": list(self.lines_hz), "period_s": PERIOD_S}
