"""The participant as their identified tracking predicts them: a reader of the drawn marker.

A HUD participant never sees the advised acceleration; they see the marker and close
the gap to it, late and through a lag, with noise of their own. That is the model
``drivermodel.tracking`` identifies in closed loop (docs/design.md §11.8):

    a(k) = K s(k) + n(k),   s(k) = alpha s(k-1) + (1 - alpha) e(k-d),   e = m - v,
    n(k) = c n(k-1) + w(k),

with a the net acceleration (applied control minus the car's resistance). :class:`MarkerTracker`
runs it forward, so that the gate's fuel count (docs/design.md §11.9) can drive a block's
lights with the participant's own tracking of whatever each model's plan draws.
"""

import math
from collections import deque

import numpy as np

from drivermodel.response import ResponseModel
from sim.validation import require


class MarkerTracker:
    """The tracking model run forward, one sample at a time.

    Parameters
    ----------
    model : ResponseModel
        The tracking identified in closed loop: delay, lag, gain (K times ``preview_s``)
        and the noise's ``noise_mps2`` and ``noise_pole``.
    preview_s : float
        The nominal tracker's time to close the gap (the model's gain is relative to it).
    sample_s : float
        The step of :meth:`net_mps2`'s calls (the model's own, ``drivermodel.tracking.SAMPLE_S``).
    rng : numpy.random.Generator
        Draws the noise.
    """

    def __init__(self, model: ResponseModel, preview_s: float, sample_s: float, rng: np.random.Generator):
        require(preview_s > 0 and sample_s > 0, "preview_s, sample_s", "numbers > 0", (preview_s, sample_s))
        self.gain_per_s = model.gain / preview_s
        self.alpha = math.exp(-sample_s / model.lag_s) if model.lag_s > 0 else 0.0
        self._seen: deque = deque(maxlen=int(round(model.delay_s / sample_s)) + 1)
        self._lagged: float | None = None
        self.pole = float(model.noise_pole)
        self._kick = float(model.noise_mps2) * math.sqrt(max(1.0 - self.pole ** 2, 0.0))
        self._noise = float(rng.normal(0.0, model.noise_mps2)) if model.noise_mps2 > 0 else 0.0
        self.rng = rng

    def net_mps2(self, marker_mps: float, speed_mps: float) -> float:
        """The net acceleration commanded at this sample, seeing the marker and speed drawn now."""
        gap = float(marker_mps) - float(speed_mps)
        if not self._seen:
            self._seen.extend([gap] * self._seen.maxlen)
            self._lagged = gap
        self._seen.append(gap)
        self._lagged = self.alpha * self._lagged + (1.0 - self.alpha) * self._seen[0]
        self._noise = self.pole * self._noise + self._kick * float(self.rng.normal())
        return self.gain_per_s * self._lagged + self._noise
