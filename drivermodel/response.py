"""The driver's response to advice -- delay, lag and gain -- identified online (docs/design.md §11.3).

The paper's driver applies the advice plus a random error, ``u^f = u + omega`` (Eq. 5).
A person acts late and eases into a change of advice, so most of their "error" is the
advice they have not caught up with yet. Here the applied control is

    u^f(k) = g x(k) + omega(k),    x(k) = a x(k-1) + (1 - a) u(k - d),

a pure delay of d steps, a first-order lag ``a = exp(-step_s / lag_s)`` and a gain g, with
the residual omega left to the Markov chain. Eliminating x gives the ARX model

    y(k) = a y(k-1) + b u(k-d) + e(k),    b = g (1 - a),

whose parameters [a, b] one Kalman filter per candidate delay estimates, and the delay
is the candidate with the lowest exponentially weighted one-step prediction error.

The regressor in place of the measured y(k-1) is, by default, the model's own noise-free
output at k-1 (output-error form, Landau's pseudo-linear regression): a person's residual
is correlated over seconds, and a measured y(k-1) carries it into the regressor, which
biases least squares towards a longer lag and a larger gain (0.34 s and +0.11 for a
HumanDriver with 0.4 m/s^2 noise of 3 s correlation); the simulated output does not, and
its one-step prediction is the one the controller plans with (x run forward from the
advice). ``output_error=False`` gives the plain ARX regression on the measured y(k-1).
"""

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.special import softmax

from sim.messages import DriverResponse
from sim.validation import require

LAG_FACTOR_RANGE = (0.0, 0.98)
"""Reported a = exp(-step_s / lag_s). Below 0 is an oscillating response no lag produces;
above 0.98 the lag is over 49 steps (25 s at 0.5 s), which is no longer a response to
advice, and g = b / (1 - a) divides by nearly 0, so its estimate is meaningless."""
GAIN_RANGE = (0.2, 2.0)
"""Reported gain g. A driver following less than a fifth of the advice is not following it
(planning through g = 0.05 would advise 20 times the wanted effect); more than twice the
advice is a mis-identification, not a driver."""
PRIOR_PARAMETERS = (0.0, 1.0)
"""Prior mean of [a, b]: the paper's driver (no lag, gain 1)."""
PRIOR_VARIANCE = 100.0
"""Prior variance of [a, b] in units of the noise variance (the filter runs with R = 1): diffuse."""
NOISE_FLOOR = 1e-12
"""Smallest mean squared error used (an exact driver predicts with no error)."""


@dataclass(frozen=True)
class ResponseModel:
    """An identified driver response, with its standard errors.

    Attributes
    ----------
    delay_s : float
        Reaction delay d * step_s.
    lag_s : float
        Time constant of the first-order lag (0: none).
    gain : float
        g: how much of the lagged advice is applied.
    delay_sd_s, lag_sd_s, gain_sd : float
        Standard errors (see :class:`ResponseIdentifier`).
    samples : int
        Steps (or, in closed loop, samples) the model was identified from.
    step_s : float
        The control step the model runs at.
    method : str
        How it was identified: ``online-output-error`` (:class:`ResponseIdentifier`, from
        advice and applied control) or ``closed-loop-pem`` (:mod:`drivermodel.tracking`,
        from marker and speed with a known excitation; its gain is on the marker,
        relative to the nominal tracker).
    excitation : dict or None
        The excitation it was identified with (``Multisine.describe()``), if any.
    noise_mps2, noise_pole : float
        In closed loop, the participant's own noise n on the net acceleration (its
        stationary standard deviation, m/s^2) and its AR(1) pole c (``drivermodel.tracking``);
        0 when not identified.
    """

    delay_s: float
    lag_s: float
    gain: float
    delay_sd_s: float
    lag_sd_s: float
    gain_sd: float
    samples: int
    step_s: float
    method: str = "online-output-error"
    excitation: dict | None = None
    noise_mps2: float = 0.0
    noise_pole: float = 0.0

    def __post_init__(self):
        require(self.step_s > 0, "step_s", "a number > 0", self.step_s)
        require(self.delay_s >= 0 and self.lag_s >= 0, "delay_s, lag_s", "numbers >= 0", (self.delay_s, self.lag_s))
        require(self.gain > 0, "gain", "a number > 0", self.gain)
        require(min(self.delay_sd_s, self.lag_sd_s, self.gain_sd) >= 0, "standard errors", "numbers >= 0")
        require(self.samples >= 0, "samples", "an integer >= 0", self.samples)

    @property
    def delay_steps(self) -> int:
        return int(round(self.delay_s / self.step_s))

    @property
    def lag_factor(self) -> float:
        """a = exp(-step_s / lag_s); 0 for no lag."""
        return math.exp(-self.step_s / self.lag_s) if self.lag_s > 0 else 0.0

    def response(self, lagged_mps2: float) -> DriverResponse:
        """The response as the controller plans through it, x(k-1) = ``lagged_mps2``."""
        return DriverResponse(self.delay_steps, self.lag_factor, self.gain, float(lagged_mps2))

    def to_json(self) -> dict:
        return {"delay_s": round(self.delay_s, 3), "lag_s": round(self.lag_s, 3), "gain": round(self.gain, 3),
                "delay_sd_s": round(self.delay_sd_s, 3), "lag_sd_s": round(self.lag_sd_s, 3),
                "gain_sd": round(self.gain_sd, 3), "samples": int(self.samples), "method": self.method,
                "excitation": self.excitation, "noise_mps2": round(self.noise_mps2, 4),
                "noise_pole": round(self.noise_pole, 4)}

    @classmethod
    def identity(cls, step_s: float, samples: int = 0) -> "ResponseModel":
        """The paper's driver: no delay, no lag, gain 1 (``u^f = u + omega``)."""
        return cls(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, samples, step_s)


def _lag_s(a: float, step_s: float) -> float:
    return -step_s / math.log(a) if a > 0.0 else 0.0


class _Candidate:
    """The ARX parameters [a, b] for one delay: filterpy's KalmanFilter with fading memory.

    The parameters are a random walk whose covariance grows by 1/lambda each step
    (``alpha^2 = 1/lambda``, i.e. process noise ``(1/lambda - 1) P``): exactly recursive
    least squares with forgetting factor lambda. The filter runs with R = 1, in units of
    the measurement noise; the noise variance is estimated from the innovations (the
    exponentially weighted mean of nu^2 / S), and P times it is the parameters' covariance.
    Each step's H is ``[y(k-1), u(k-d)]``, with y(k-1) the output the filter's own
    parameters gave at k-1 in output-error form (the measured one at a run's start).
    """

    def __init__(self, forgetting: float, output_error: bool):
        from filterpy.kalman import KalmanFilter  # here: filterpy loads scipy.stats (2 s), which a planner never needs
        self.kf = KalmanFilter(dim_x=2, dim_z=1)
        self.kf.x = np.array([[PRIOR_PARAMETERS[0]], [PRIOR_PARAMETERS[1]]])
        self.kf.P = np.eye(2) * PRIOR_VARIANCE
        self.kf.R = np.eye(1)
        self.kf.Q = np.zeros((2, 2))
        self.kf.alpha = 1.0 / math.sqrt(forgetting)
        self.forgetting = forgetting
        self.squared_error = 0.0   # weighted sum of nu^2 (the delay score)
        self.normalised = 0.0      # weighted sum of nu^2 / S (the noise variance)
        self.weight = 0.0          # the weights' sum
        self.output_error = output_error
        self.simulated: float | None = None  # the filter's output at the last step

    def update(self, previous_applied: float, acted_on: float, applied: float, scored: bool) -> None:
        previous = self.simulated if self.output_error and self.simulated is not None else previous_applied
        h = np.array([[previous, acted_on]])
        self.kf.predict()
        self.kf.update(np.array([[applied]]), H=h)
        self.simulated = float((h @ self.kf.x)[0, 0])
        nu, s = float(self.kf.y[0, 0]), float(self.kf.S[0, 0])
        self.squared_error *= self.forgetting
        self.normalised *= self.forgetting
        self.weight *= self.forgetting
        if scored:
            self.squared_error += nu * nu
            self.normalised += nu * nu / s
            self.weight += 1.0

    @property
    def mse(self) -> float:
        """Exponentially weighted mean squared one-step prediction error."""
        return max(self.squared_error / self.weight, NOISE_FLOOR) if self.weight > 0 else math.inf

    @property
    def covariance(self) -> np.ndarray:
        noise = self.normalised / self.weight if self.weight > 0 else 1.0
        return self.kf.P * noise


class ResponseIdentifier:
    """Online identification of the delay, lag and gain from advised and applied control.

    Parameters
    ----------
    step_s : float
        The control step.
    max_delay_steps : int
        Candidate delays are 0..max_delay_steps (2 s at the 0.5 s step by default).
    forgetting : float
        lambda in (0, 1]: the filters and the scores remember about 1 / (1 - lambda) steps.
    min_samples : int
        ``model`` is the identity until this many steps were used.
    warmup_steps : int
        The first prediction errors (of filters still leaving their diffuse prior) do not
        count towards the delay choice.
    output_error : bool
        Regress on the model's own output at k-1 (default) rather than the measured one
        (see the module docstring).

    Notes
    -----
    Uncertainty: the lag's and the gain's standard errors come from the chosen filter's
    covariance by the delta method (the gain's through the gradient of b / (1 - a); the
    lag's as half the change of the lag over a +- sd(a), the secant form, because
    -step / ln a is steep near a = 0); the delay's is the spread of a softmax over the
    candidates with logits ``-n/2 ln mse_d`` (their Gaussian predictive likelihoods,
    n the effective number of scored steps). Correlated residuals make both optimistic.
    """

    def __init__(self, step_s: float, max_delay_steps: int = 4, forgetting: float = 0.995, min_samples: int = 20,
                 warmup_steps: int = 10, output_error: bool = True):
        require(step_s > 0, "step_s", "a number > 0", step_s)
        require(int(max_delay_steps) == max_delay_steps and max_delay_steps >= 0, "max_delay_steps",
                "an integer >= 0", max_delay_steps)
        require(0.0 < forgetting <= 1.0, "forgetting", "a number in (0, 1]", forgetting)
        require(min_samples >= 1 and warmup_steps >= 0, "min_samples, warmup_steps", "integers >= 1 and >= 0",
                (min_samples, warmup_steps))
        self.step_s, self.max_delay_steps, self.forgetting = float(step_s), int(max_delay_steps), float(forgetting)
        self.min_samples, self.warmup_steps = int(min_samples), int(warmup_steps)
        self._candidates = [_Candidate(forgetting, output_error) for _ in range(self.max_delay_steps + 1)]
        self._advice: deque = deque(maxlen=self.max_delay_steps + 1)
        self._previous_applied: float | None = None
        self.samples = 0

    def update(self, advised_mps2: float, applied_mps2: float) -> None:
        """One control step: the advice shown and the control the driver applied."""
        if not self._advice:
            self._advice.extend([advised_mps2] * self._advice.maxlen)  # as if the advice had been constant
        self._advice.append(advised_mps2)
        if self._previous_applied is not None:
            scored = self.samples >= self.warmup_steps
            for d, candidate in enumerate(self._candidates):
                candidate.update(self._previous_applied, self._advice[-1 - d], applied_mps2, scored)
            self.samples += 1
        self._previous_applied = float(applied_mps2)

    def end_run(self) -> None:
        """A break: the next step has no previous step to regress on (the parameters stay)."""
        self._advice.clear()
        self._previous_applied = None
        for candidate in self._candidates:
            candidate.simulated = None

    @property
    def model(self) -> ResponseModel:
        """The current estimate (the identity until ``min_samples`` steps were used)."""
        mse = np.array([c.mse for c in self._candidates])
        if self.samples < self.min_samples or not np.all(np.isfinite(mse)):
            return ResponseModel.identity(self.step_s, self.samples)
        d = int(np.argmin(mse))
        best = self._candidates[d]
        (a_raw,), (b,) = best.kf.x
        cov = best.covariance
        a = float(np.clip(a_raw, *LAG_FACTOR_RANGE))
        gain = float(np.clip(b / (1.0 - a), *GAIN_RANGE))
        gradient = np.array([b / (1.0 - a) ** 2, 1.0 / (1.0 - a)])
        gain_sd = math.sqrt(max(float(gradient @ cov @ gradient), 0.0))
        a_sd = math.sqrt(max(float(cov[0, 0]), 0.0))
        ends = np.clip([a - a_sd, a + a_sd], *LAG_FACTOR_RANGE)
        lag_sd = abs(_lag_s(float(ends[1]), self.step_s) - _lag_s(float(ends[0]), self.step_s)) / 2.0
        weights = softmax(-0.5 * best.weight * np.log(mse))
        delay_sd = math.sqrt(float(weights @ (np.arange(mse.size) - d) ** 2)) * self.step_s
        return ResponseModel(d * self.step_s, _lag_s(a, self.step_s), gain, delay_sd, lag_sd, gain_sd,
                             self.samples, self.step_s)


class ResponsePredictor:
    """Runs a response model forward on the advice: the applied control it predicts, step by step.

    Keeps the lagged advice x and the advice history of one run; before the run's first
    advice the advice is taken to have been constant (x starts at the first advice).

    Parameters
    ----------
    max_delay_steps : int
        The longest delay a model given to :meth:`advance` may have.
    """

    def __init__(self, max_delay_steps: int):
        self._advice: deque = deque(maxlen=int(max_delay_steps) + 1)
        self._lagged: float | None = None

    def advance(self, advised_mps2: float, model: ResponseModel) -> float:
        """Take step k's advice; returns the predicted applied control g x(k) (omega excluded)."""
        require(model.delay_steps < self._advice.maxlen, "delay_steps",
                f"at most {self._advice.maxlen - 1}", model.delay_steps)
        if not self._advice:
            self._advice.extend([advised_mps2] * self._advice.maxlen)
            self._lagged = float(advised_mps2)
        self._advice.append(advised_mps2)
        a = model.lag_factor
        self._lagged = a * self._lagged + (1.0 - a) * self._advice[-1 - model.delay_steps]
        return model.gain * self._lagged

    @property
    def lagged_mps2(self) -> float | None:
        """x after the last step, i.e. x(k-1) before step k acts; None before the run's first step."""
        return self._lagged

    def end_run(self) -> None:
        """The next advice starts a new run."""
        self._advice.clear()
        self._lagged = None


def predicted_response(advised_mps2, model: ResponseModel) -> np.ndarray:
    """The applied control g x(k) a response model predicts for a run of advice."""
    predictor = ResponsePredictor(model.delay_steps)
    return np.array([predictor.advance(u, model) for u in np.asarray(advised_mps2, dtype=float)])


def residuals(advised_mps2, applied_mps2, model: ResponseModel) -> np.ndarray:
    """omega(k) = u^f(k) - g x(k) over one run, under a fixed response model."""
    applied = np.asarray(applied_mps2, dtype=float)
    require(applied.shape == np.shape(advised_mps2), "applied_mps2", "one value per advice", applied.shape)
    return applied - predicted_response(advised_mps2, model)
