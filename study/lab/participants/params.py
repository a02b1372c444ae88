"""The synthetic participants' parameters: their ranges, streams and dataclasses.

Each participant's parameters are drawn from the ranges below, seeded by the
participant's number (:meth:`ParticipantParams.draw`), so participant 7 is the same
person in every session. Both kinds share :class:`ParticipantParams`'s fields, those of
:data:`COMMON_RANGES` and the perception delay ``delay_s``.
"""

from dataclasses import dataclass
from typing import ClassVar, Self

import numpy as np

from sim.validation import require, require_non_negative, require_positive

KEYBOARD_STREAM = 21
"""Stream of the keyboard participants' parameters: ``default_rng([number, KEYBOARD_STREAM])``."""
PEDAL_STREAM = 22
"""Stream of the pedal participants' parameters: ``default_rng([number, PEDAL_STREAM])``."""
PEDAL_NOISE_STREAM = 23
"""Stream of a pedal participant's noise: ``default_rng([number, PEDAL_NOISE_STREAM, seed])``."""
MAX_ERROR_SCALE = 10.0
"""The largest planted error scale (docs/design.md §12.5): beyond it a pedal
participant's noise exceeds the car's whole control range."""

COMMON_RANGES = {
    "cruise_fraction": (0.75, 0.95),
    "comfort_accel_mps2": (0.8, 1.5),
    "comfort_decel_mps2": (1.5, 2.5),
    "stop_margin_m": (1.0, 4.0),
    "anticipation_decel_mps2": (0.5, 2.0),
}
"""Parameters every HUD participant has (ours, not from the literature):

- ``cruise_fraction``: without advice they drive at this fraction of the road's limit
  (``VehicleParams.v_max_mps``; participants are told the limit).
- ``comfort_accel_mps2``: they accelerate no harder than this, typical of cars pulling
  away in traffic.
- ``comfort_decel_mps2``: they brake for a stop once it takes this much. AASHTO's design
  deceleration for stopping at a signal, 3.4 m/s^2, is one most drivers can exceed; we
  stay below the car's brake (``u_min_mps2 = -3``) so that a late, lagged driver still
  has braking to spare.
- ``stop_margin_m``: how far before the stop line they aim to stand.
- ``anticipation_decel_mps2``: without advice, the deceleration over which they plan the
  approach to a light they will stop for (``LightRule.anticipated_kmh``): from a driver
  who lifts off far out and coasts in gear, about 0.5-1 m/s^2, to one who keeps their
  speed and brakes at about their comfortable deceleration (ours; drawn last, so the
  other parameters are drawn as before it was added).
"""

KEYBOARD_RANGES = {
    "delay_s": (0.2, 0.6),
    "dwell_s": (0.25, 0.55),
    "threshold_kmh": (1.0, 3.0),
    "hysteresis_kmh": (1.0, 2.0),
    "brake_margin_kmh": (1.0, 4.0),
    "lead_s": (1.0, 2.0),
    **COMMON_RANGES,
}
"""Ranges (uniform) of a keyboard participant's parameters, besides :data:`COMMON_RANGES`.

- ``delay_s``: perception-to-action delay. McRuer & Jex (1967) review the crossover
  model's effective time delay in compensatory tracking as a few tenths of a second,
  longer for higher-order plants; reading a number off a screen rather than following
  a continuous error, we let it reach 0.6 s.
- ``dwell_s``: the shortest time between two switches of the relay. Intermittent
  control (Gawthrop et al., Biol. Cybern. 2011) models human control as open-loop
  intervals separated by a refractory period; van de Kamp, Gawthrop et al. (PLoS
  Comput. Biol. 2013) measured it at about 0.25, 0.35 and 0.55 s for zero-, first- and
  second-order plants, the range used here.
- ``threshold_kmh``: the relay's dead band either side of the marker when no band is
  drawn (Young & Meiry's 1965 operator switches a three-mode control, push-off-push,
  and leaves small errors alone); the values are ours (a readout in whole km/h cannot
  show less than 1 km/h).
- ``hysteresis_kmh``: how far back inside the band a held key is released (ours).
- ``brake_margin_kmh``: how far above the band they let the speed go before braking
  rather than coasting (ours; drivers prefer lifting off to braking).
- ``lead_s``: with the lever, they judge the speed this far ahead from the needle's
  motion (over :data:`study.lab.participants.keyboard.TREND_WINDOW_S`). Taps set the lever's level, which the car
  integrates into speed: a double integrator, for which McRuer & Jex (1967) find the
  operator generating lead. Without it the relay overshoots the band by tens of km/h.
  The values are ours.
"""

PEDAL_RANGES = {
    "delay_s": (0.2, 0.6),
    "gain_per_s": (0.3, 0.8),
    "lag_s": (0.1, 0.4),
    "noise_mps2": (0.05, 0.15),
    "correlation_s": (0.5, 2.0),
    **COMMON_RANGES,
}
"""Ranges (uniform) of a pedal participant's parameters, besides :data:`COMMON_RANGES`.

- ``delay_s``: as for the keyboard (McRuer & Jex 1967).
- ``gain_per_s``: net acceleration wanted per m/s of speed below the marker. On a plant
  that integrates, as speed integrates acceleration, the crossover model (McRuer & Jex
  1967) has the operator act as a gain with a delay; for speed, car-following models put
  that gain near 0.5 1/s (Helly 1959), the middle of this range.
- ``lag_s``: neuromuscular lag of the foot on the pedal. McRuer & Jex's precision model
  and the quasi-linear models van der El et al. (IEEE THMS 2018) fit to tracking data
  have a neuromuscular lag of the order of 0.1 s for a hand on a stick; a foot on a
  pedal is slower, up to 0.4 s here (ours).
- ``noise_mps2``, ``correlation_s``: the foot's Ornstein-Uhlenbeck noise on the pedal
  (ours). Smaller and faster than :data:`drivermodel.human.HUMAN_RANGES` (0.1-0.2 m/s^2
  over 1-5 s), which stand for all of a driver's error against the advice; here the
  delayed, lagged tracking of a rounded readout makes most of that error itself.
"""


def check_error_scale(error_scale: float) -> float:
    """``error_scale`` as a float, if it is a number in (0, :data:`MAX_ERROR_SCALE`].

    Raises
    ------
    InvalidField
        (a ``ValueError``) naming ``error_scale`` otherwise.
    """
    number = isinstance(error_scale, (int, float, np.integer, np.floating)) and not isinstance(error_scale, bool)
    require(number and 0 < error_scale <= MAX_ERROR_SCALE, "error_scale",
            f"a number in (0, {MAX_ERROR_SCALE:g}]", error_scale)
    return float(error_scale)


def scale_described(error_scale: float) -> dict:
    """A planted error scale for a participant's description; nothing at 1 (as before there was one)."""
    return {} if error_scale == 1.0 else {"error_scale": error_scale}


@dataclass(frozen=True)
class _DelayFirst:
    """``delay_s``, every participant's first parameter.

    A dataclass lists its bases' fields before its own, in reverse method resolution
    order. A kind's parameters derive from :class:`ParticipantParams` and from their own
    fields' class, both derived from this one, so that their fields keep the order of
    their ranges (``delay_s``, the kind's own, then :data:`COMMON_RANGES`'): the order
    in which they are drawn and recorded.
    """

    delay_s: float = 0.4


@dataclass(frozen=True)
class ParticipantParams(_DelayFirst):
    """The parameters every HUD participant has: ``delay_s`` and those of :data:`COMMON_RANGES`.

    A kind's parameters set the class attributes ``RANGES`` (every field's range, in the
    order they are drawn) and ``STREAM`` (their random stream).

    Raises
    ------
    InvalidField
        (a ``ValueError``) naming the first field out of its domain.
    """

    RANGES: ClassVar[dict[str, tuple[float, float]]]
    STREAM: ClassVar[int]

    cruise_fraction: float = 0.85
    comfort_accel_mps2: float = 1.2
    comfort_decel_mps2: float = 2.0
    stop_margin_m: float = 2.5
    anticipation_decel_mps2: float = 1.0

    def __post_init__(self):
        require_non_negative(self, "delay_s", "stop_margin_m")
        require_positive(self, "comfort_accel_mps2", "comfort_decel_mps2", "anticipation_decel_mps2")
        require(0 < self.cruise_fraction <= 1, "cruise_fraction", "a fraction in (0, 1]", self.cruise_fraction)

    @classmethod
    def draw(cls, number: int) -> Self:
        """Participant ``number``'s parameters, uniform in ``cls.RANGES``.

        Seeded by ``number`` (>= 0) and the kind's ``cls.STREAM``,
        ``default_rng([number, STREAM])``, one draw per field in the order of
        ``RANGES``: the same number gives the same person.

        Raises
        ------
        InvalidField
            (a ``ValueError``) naming ``number`` unless it is an integer >= 0.
        """
        require(isinstance(number, (int, np.integer)) and not isinstance(number, bool) and number >= 0, "number",
                "a participant number >= 0", number)
        rng = np.random.default_rng([int(number), cls.STREAM])
        return cls(**{name: float(rng.uniform(low, high)) for name, (low, high) in cls.RANGES.items()})


@dataclass(frozen=True)
class _KeyboardFields(_DelayFirst):
    """A keyboard participant's own parameters, after ``delay_s`` (see :class:`_DelayFirst`)."""

    dwell_s: float = 0.4
    threshold_kmh: float = 2.0
    hysteresis_kmh: float = 1.5
    brake_margin_kmh: float = 2.5
    lead_s: float = 1.5


@dataclass(frozen=True)
class KeyboardParticipantParams(ParticipantParams, _KeyboardFields):
    """One keyboard participant (fields and ranges: :data:`KEYBOARD_RANGES`)."""

    RANGES = KEYBOARD_RANGES
    STREAM = KEYBOARD_STREAM

    def __post_init__(self):
        super().__post_init__()
        require_non_negative(self, "dwell_s", "hysteresis_kmh", "brake_margin_kmh", "lead_s")
        require_positive(self, "threshold_kmh")


@dataclass(frozen=True)
class _PedalFields(_DelayFirst):
    """A pedal participant's own parameters, after ``delay_s`` (see :class:`_DelayFirst`)."""

    gain_per_s: float = 0.5
    lag_s: float = 0.25
    noise_mps2: float = 0.15
    correlation_s: float = 3.0


@dataclass(frozen=True)
class PedalParticipantParams(ParticipantParams, _PedalFields):
    """One pedal participant (fields and ranges: :data:`PEDAL_RANGES`)."""

    RANGES = PEDAL_RANGES
    STREAM = PEDAL_STREAM

    def __post_init__(self):
        super().__post_init__()
        require_non_negative(self, "noise_mps2")
        require_positive(self, "gain_per_s", "lag_s", "correlation_s")
