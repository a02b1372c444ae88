"""A participant's tracking of the drawn marker, identified in closed loop (docs/design.md §11.8).

A HUD participant closes the gap between the drawn marker m and the speed v they read,
late and through a lag. Sampled every ``step_s`` (0.1 s), the model is

    a(k) = K s(k) + n(k),    s(k) = alpha s(k-1) + (1 - alpha) e(k-d),    e = m - v,
    n(k) = c n(k-1) + w(k),

with a the car's net acceleration they command (applied control minus the resistance,
Eq. 1), d their delay in samples, alpha = exp(-step_s / lag_s) their lag, K their gain
per second on the gap, and n their own correlated noise (an AR(1) noise model, white w).

The advice feeds back on v, so e carries the participant's past noise, and fitting the
response alone (output error, or least squares on the measured output) is biased in
closed loop (Forssell & Ljung, Automatica 1999). The prediction-error method with a
noise model, the direct method, is consistent in closed loop when the noise model holds
(Ljung, System Identification, 1999, §13.4; Drop et al. 2016 use it for preview
tracking): it minimises the one-step prediction error w(k) = n(k) - c n(k-1). The known
excitation on the marker (:mod:`drivermodel.excitation`) keeps the loop informative.

Structure: for every delay d and lag on a grid, K and c are fitted by alternating least
squares on the first part of the record, and the candidate with the least one-step
prediction error on the rest (held out) is chosen, not one picked by an information
criterion. Only samples in which the participant tracks are fitted: moving, not deciding
on a light (the caller marks them), and with a gap to the marker within
:data:`LINEAR_WITHIN_MPS` (larger gaps are closed at the participant's comfort limits, not
in proportion). In a first test the instrumental-variable estimate, with the excitation
and the SPaT-only target as instruments, recovered the lag within 30% in 3 of 12
closed-loop practice blocks of pedal participants (weak instruments), this method in 12
of 12 (docs/findings.md). scipy's ``lfilter`` runs the model; the maintained
identification packages (SIPPY, sysidentpy) fit ARX/ARMAX forms on contiguous records
and take neither a pure delay with a lag nor masked samples.
"""

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import softmax

from drivermodel.response import GAIN_RANGE, ResponseModel
from sim.validation import require

SAMPLE_S = 0.1
"""The tracking record's sample step: six frames at 60 Hz; a delay is resolved to it."""
LAG_GRID_S = tuple(round(0.05 * i, 2) for i in range(1, 41))
"""The lags tried (s): 0.05 to 2 s in steps of 0.05 s."""
HELD_OUT = 0.4
"""Share of the record, at its end, on which the structure is chosen."""
MIN_SAMPLES = 300
"""The fewest tracking samples (30 s) identified from; fewer give no model."""
LINEAR_WITHIN_MPS = 1.5
"""Samples whose gap to the marker exceeds this are not fitted (see the module docstring)."""
NOISE_POLE_RANGE = (0.0, 0.99)
"""c of the AR(1) noise model is held to this."""
ALTERNATIONS = 4
"""Rounds of alternating least squares for K and c."""


@dataclass(frozen=True, eq=False)
class TrackingRecord:
    """What a block showed and what the participant did, every ``step_s``.

    Attributes
    ----------
    step_s : float
    marker_mps : array (n,)
        The marker drawn, excitation included.
    speed_mps : array (n,)
    net_mps2 : array (n,)
        The applied control minus the car's resistance at that speed.
    tracking : array of bool (n,), optional
        Samples in which the participant can be expected to track the marker: moving, and
        not deciding on a light, where a person stops or goes by the light, not by the
        marker. Only those are fitted (all when omitted).
    """

    step_s: float
    marker_mps: np.ndarray
    speed_mps: np.ndarray
    net_mps2: np.ndarray
    tracking: np.ndarray | None = None

    def __post_init__(self):
        require(self.step_s > 0, "step_s", "a number > 0", self.step_s)
        n = len(self.marker_mps)
        if self.tracking is None:
            object.__setattr__(self, "tracking", np.ones(n, dtype=bool))
        for name in ("speed_mps", "net_mps2", "tracking"):
            require(len(getattr(self, name)) == n, name, f"{n} samples, as marker_mps", len(getattr(self, name)))

    @property
    def samples(self) -> int:
        return len(self.marker_mps)


@dataclass(frozen=True)
class _Candidate:
    """One structure (delay, lag) fitted: its gain, noise pole, held-out score and fit's gain sd."""

    delay: int
    lag_s: float
    gain_per_s: float
    noise_pole: float
    held_out_mse: float
    gain_sd: float


def identify_tracking(record: TrackingRecord, control_step_s: float, preview_s: float, max_delay_s: float = 1.0,
                      excitation: dict | None = None) -> ResponseModel | None:
    """The participant's delay, lag and gain on the marker, by the prediction-error method.

    Parameters
    ----------
    record : TrackingRecord
    control_step_s : float
        The control step the model is planned at (the model's ``step_s``).
    preview_s : float
        The nominal tracker's time to close the gap (the marker formulation's
        ``tracking_s``): the gain reported is K times it, 1 for the nominal tracker.
    max_delay_s : float
        The longest delay considered.
    excitation : dict, optional
        The excitation's description, kept in the model.

    Returns
    -------
    ResponseModel or None
        ``method`` ``"closed-loop-pem"``, with the noise model's pole and stationary
        standard deviation (from the held-out innovations); ``None`` with fewer than
        :data:`MIN_SAMPLES` tracking samples. The lag's and delay's standard deviations
        are the spread of the held-out scores' Gaussian likelihood weights over the grid
        (about the chosen delay and, at it, over the lags); the gain's is the
        least-squares one.
    """
    h = record.step_s
    a = np.asarray(record.net_mps2, dtype=float)
    gap = np.asarray(record.marker_mps, dtype=float) - np.asarray(record.speed_mps, dtype=float)
    tracking = np.asarray(record.tracking, dtype=bool)
    split = int(record.samples * (1.0 - HELD_OUT))
    candidates = []
    for d in range(min(int(round(max_delay_s / h)), gap.size - 1) + 1):
        seen = np.concatenate((np.full(d, gap[0]), gap[:gap.size - d]))  # e(k - d)
        usable = tracking & (np.abs(seen) <= LINEAR_WITHIN_MPS)
        usable[1:] &= usable[:-1].copy()  # the noise model needs the step before too
        usable[0] = False
        if usable[:split].sum() < MIN_SAMPLES * (1.0 - HELD_OUT) or not usable[split:].any():
            continue
        for lag_s in LAG_GRID_S:
            candidates.append(_fit(a, seen, usable, split, d, lag_s, h))
    if not candidates:
        return None
    scores = np.array([c.held_out_mse for c in candidates])
    best = candidates[int(np.argmin(scores))]
    held = int(record.samples - split)
    weights = softmax(-0.5 * held * np.log(np.maximum(scores, 1e-12)))
    delays, lags = np.array([c.delay for c in candidates]), np.array([c.lag_s for c in candidates])
    delay_sd = math.sqrt(float(weights @ (delays - best.delay) ** 2)) * h
    at_delay = delays == best.delay
    lag_sd = math.sqrt(float(weights[at_delay] @ (lags[at_delay] - best.lag_s) ** 2 / weights[at_delay].sum()))
    gain = float(np.clip(best.gain_per_s * preview_s, *GAIN_RANGE))
    noise_sd = math.sqrt(best.held_out_mse / (1.0 - best.noise_pole ** 2))  # n's stationary sd, from w's
    return ResponseModel(best.delay * h, best.lag_s, gain, delay_sd, lag_sd, best.gain_sd * preview_s,
                         int(tracking.sum()), control_step_s, method="closed-loop-pem", excitation=excitation,
                         noise_mps2=noise_sd, noise_pole=best.noise_pole)


def _fit(a: np.ndarray, seen: np.ndarray, usable: np.ndarray, split: int, d: int, lag_s: float,
         h: float) -> _Candidate:
    """K and c for one (delay, lag) on the samples before ``split``; scored after it."""
    from scipy.signal import lfilter  # here: scipy.signal loads scipy.stats (2 s), which a session mostly never needs
    alpha = math.exp(-h / lag_s)
    lagged = lfilter([1.0 - alpha], [1.0, -alpha], seen)  # s(k), from s = e(0) at rest
    fit, test = usable.copy(), usable.copy()
    fit[split:], test[:split] = False, False
    pole, gain, gain_sd = 0.0, 0.0, math.inf
    for _ in range(ALTERNATIONS):
        y, x = a[1:] - pole * a[:-1], lagged[1:] - pole * lagged[:-1]  # the noise model's whitening
        f = fit[1:]
        sxx = float(x[f] @ x[f])
        if sxx <= 0:
            return _Candidate(d, lag_s, 0.0, 0.0, math.inf, math.inf)
        gain = float(x[f] @ y[f]) / sxx
        residual = a - gain * lagged
        before, after = residual[:-1][f], residual[1:][f]
        pole = float(np.clip(before @ after / max(before @ before, 1e-12), *NOISE_POLE_RANGE))
        white = y[f] - gain * x[f]
        gain_sd = math.sqrt(float(white @ white) / max(f.sum() - 2, 1) / sxx)
    residual = a - gain * lagged
    innovation = residual[1:] - pole * residual[:-1]
    return _Candidate(d, lag_s, gain, pole, float(np.mean(innovation[test[1:]] ** 2)), gain_sd)
