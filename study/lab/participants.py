"""Synthetic participants at the HUD: stand-ins for a person in the lab (docs/design.md §11.1).

The ``drivermodel`` drivers read the advised acceleration itself. A participant cannot.
They see the HUD, a :class:`study.lab.display.Display` rounded as drawn: the speed in
whole km/h, the advised-speed marker (looking ``preview_s`` ahead) and its tolerance
band, the cue (accelerate, hold, ease off), the light's colour, whole-second countdown
and whole-metre distance, and their own pedal bars. They act on it late, through the
keys or pedals a person uses. The participants here perceive only that display,
``delay_s`` after it was drawn (they keep the displays they were shown, with their
times), so that the lab can be run end to end without a person and still face a
driver who lags, quantises and reads the advice as a person would:

- ``keyboard`` (:class:`KeyboardParticipant`): a three-mode relay (Up, nothing, Down)
  with a dead band (the drawn band, or its own threshold without one), hysteresis and a
  minimum dwell between switches: the on-off operator Young & Meiry (1965) found people
  to become when the plant lags, here forced on them by a keyboard. It presses the arrow keys of a real
  :class:`study.lab.inputs.KeyboardInput`. In ``ramp`` mode it holds Up below the band
  and Down only above the band by more than a personal brake margin, so the pedals move
  only as the keyboard's ramps let them. In ``lever`` mode it taps one step per dwell
  while outside the band and none inside (an integrating strategy), judging the speed
  ``lead_s`` ahead from the needle's motion.
- ``pedal`` (:class:`PedalParticipant`): a speed tracker. It wants the net acceleration
  ``gain_per_s * (advised - speed)`` and applies it with the pedal that also overcomes
  the car's resistance at the speed it reads (learned in the practice block), through a
  first-order neuromuscular lag, with Ornstein-Uhlenbeck pedal noise.
- ``perfect``: applies the advice exactly per control step. It is the lab's ideal
  reference and the only one that reads ``advised_mps2``.

Both HUD participants use the cue as a person does (never accelerate on "ease off",
never brake on "accelerate"), accelerate no harder than is comfortable, drive at a
speed of their own in a block without advice, and obey the light from what is drawn
(:class:`LightRule`). On red, when at the speed they read they would reach the stop line
before it turns green, they stop ``stop_margin_m`` before it, braking once the stop
takes their comfortable deceleration. On a green that ends before they arrive they stop
too if they can do so comfortably, and otherwise go on.

Each participant's parameters are drawn from the ranges below, seeded by the
participant's number (:meth:`KeyboardParticipantParams.draw`), so participant 7 is the
same person in every session.

An ``error_scale`` other than 1 plants an effect for testing an analysis (docs/design.md
§12.5): the same person, with errors larger by that factor. A pedal participant's foot
noise (``noise_mps2``) is that many times larger; a keyboard participant accepts a band
that many times wider about the marker (the drawn band, or their own threshold), and
releases and brakes that many times later (``hysteresis_kmh``, ``brake_margin_kmh``).
Their drawn parameters, perception and light rule are unchanged.
"""

import math
from collections import deque
from dataclasses import asdict, dataclass

import numpy as np

from drivermodel.synthetic import PerfectDriver
from sim.params import VehicleParams
from sim.validation import require, require_non_negative, require_positive
from sim.vehicle import resistance_mps2
from study.lab.display import Display
from study.lab.inputs import (KEYBOARD_MODES, FrameInput, InputSource, KeyboardInput, Pedals, SyntheticInput,
                              pedals_for)

KMH_PER_MPS = 3.6
PARTICIPANT_KINDS = ("keyboard", "pedal", "perfect")
KEYBOARD_STREAM = 21
"""Stream of the keyboard participants' parameters: ``default_rng([number, KEYBOARD_STREAM])``."""
PEDAL_STREAM = 22
"""Stream of the pedal participants' parameters: ``default_rng([number, PEDAL_STREAM])``."""
PEDAL_NOISE_STREAM = 23
"""Stream of a pedal participant's noise: ``default_rng([number, PEDAL_NOISE_STREAM, seed])``."""
MAX_ERROR_SCALE = 10.0
"""The largest planted error scale (docs/design.md §12.5): beyond it a pedal
participant's noise exceeds the car's whole control range."""

COUNTDOWN_MARGIN_S = 0.5
"""A red counted down in whole seconds may last half a second longer than it reads: a
participant arriving within that of the switch stops. (Their perception delay needs no
margin: the countdown and the distance they read are equally old.)"""
RELEASE_MARGIN_S = 2.0
"""A participant stopping for a red drives on again once, at the speed they are heading
for (or faster, at the speed they read), they would arrive this much after it turns
green (they braked early, or the advice slows them) ..."""
RELEASE_MIN_KMH = 15.0
"""... unless they are already slower than this: then they stop and wait."""
NEW_LIGHT_JUMP_M = 5.0
"""The drawn distance growing by more than this means the next light is shown."""
TREND_WINDOW_S = 1.0
"""How far back a keyboard participant looks at the needle to judge its motion."""
HOLD_MPS2 = 1.0
"""The brake a pedal participant holds (as a control, m/s^2) standing at a red ..."""
STANDSTILL_KMH = 5.0
"""... and from this speed on, braking for it."""

COMMON_RANGES = {
    "cruise_fraction": (0.75, 0.95),
    "comfort_accel_mps2": (0.8, 1.5),
    "comfort_decel_mps2": (1.5, 2.5),
    "stop_margin_m": (1.0, 4.0),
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
  motion (over :data:`TREND_WINDOW_S`). Taps set the lever's level, which the car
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


def _draw(cls, ranges: dict, number: int, stream: int):
    """Parameters of class ``cls`` uniform in ``ranges``, seeded by participant ``number`` (>= 0)
    and the kind's ``stream``: the same number gives the same person."""
    require(isinstance(number, (int, np.integer)) and not isinstance(number, bool) and number >= 0, "number",
            "a participant number >= 0", number)
    rng = np.random.default_rng([int(number), stream])
    return cls(**{name: float(rng.uniform(low, high)) for name, (low, high) in ranges.items()})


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


def _check_common(params) -> None:
    require_non_negative(params, "delay_s", "stop_margin_m")
    require_positive(params, "comfort_accel_mps2", "comfort_decel_mps2")
    require(0 < params.cruise_fraction <= 1, "cruise_fraction", "a fraction in (0, 1]", params.cruise_fraction)


@dataclass(frozen=True)
class KeyboardParticipantParams:
    """One keyboard participant (fields and ranges: :data:`KEYBOARD_RANGES`)."""

    delay_s: float = 0.4
    dwell_s: float = 0.4
    threshold_kmh: float = 2.0
    hysteresis_kmh: float = 1.5
    brake_margin_kmh: float = 2.5
    lead_s: float = 1.5
    cruise_fraction: float = 0.85
    comfort_accel_mps2: float = 1.2
    comfort_decel_mps2: float = 2.0
    stop_margin_m: float = 2.5

    def __post_init__(self):
        _check_common(self)
        require_non_negative(self, "dwell_s", "hysteresis_kmh", "brake_margin_kmh", "lead_s")
        require_positive(self, "threshold_kmh")

    @classmethod
    def draw(cls, number: int) -> "KeyboardParticipantParams":
        """Participant ``number``'s parameters, uniform in :data:`KEYBOARD_RANGES` (see :func:`_draw`)."""
        return _draw(cls, KEYBOARD_RANGES, number, KEYBOARD_STREAM)


@dataclass(frozen=True)
class PedalParticipantParams:
    """One pedal participant (fields and ranges: :data:`PEDAL_RANGES`)."""

    delay_s: float = 0.4
    gain_per_s: float = 0.5
    lag_s: float = 0.25
    noise_mps2: float = 0.15
    correlation_s: float = 3.0
    cruise_fraction: float = 0.85
    comfort_accel_mps2: float = 1.2
    comfort_decel_mps2: float = 2.0
    stop_margin_m: float = 2.5

    def __post_init__(self):
        _check_common(self)
        require_non_negative(self, "noise_mps2")
        require_positive(self, "gain_per_s", "lag_s", "correlation_s")

    @classmethod
    def draw(cls, number: int) -> "PedalParticipantParams":
        """Participant ``number``'s parameters, uniform in :data:`PEDAL_RANGES` (see :func:`_draw`)."""
        return _draw(cls, PEDAL_RANGES, number, PEDAL_STREAM)


class DelayedDisplay:
    """What a participant perceives now: the display drawn ``delay_s`` ago.

    Parameters
    ----------
    delay_s : float
        Perception delay, >= 0.
    """

    def __init__(self, delay_s: float):
        self.delay_s = delay_s
        self._shown: deque[tuple[float, Display]] = deque()

    def perceive(self, time_s: float, display: Display | None) -> Display | None:
        """Note ``display`` as shown at ``time_s``; return the latest display shown at least
        ``delay_s`` ago (``None`` until there is one)."""
        if display is not None:
            self._shown.append((time_s, display))
        seen_by = time_s - self.delay_s + 1e-9
        while len(self._shown) > 1 and self._shown[1][0] <= seen_by:
            self._shown.popleft()
        if self._shown and self._shown[0][0] <= seen_by:
            return self._shown[0][1]
        return None


class LightRule:
    """Whether a participant is stopping for the light, from what the HUD draws.

    On red they stop when, at the speed they read, they would reach the stop line before
    the countdown ends (plus :data:`COUNTDOWN_MARGIN_S`) and the car can still stop at
    full brake after their delay. Once stopping they wait for green, unless, still
    driving at :data:`RELEASE_MIN_KMH` or more, they would now arrive
    :data:`RELEASE_MARGIN_S` after it even at the speed they head for. On green they
    stop when they would arrive after the countdown ends and can stop at
    ``comfort_decel_mps2``; otherwise they go on, as drivers do in the dilemma zone.

    Parameters
    ----------
    comfort_decel_mps2 : float
        The deceleration at which they start braking.
    stop_margin_m : float
        Where they aim to stand, before the stop line.
    max_decel_mps2 : float
        The car's full brake (``-u_min_mps2``): a red they cannot stop for, they run.
    delay_s : float
        Their perception delay.
    reaction_s : float
        How long their braking takes to bite after what they read (the delay and the
        pedal's response), which they allow for as the stopping sight distance does
        (AASHTO: a reaction distance plus a braking distance).
    """

    def __init__(self, comfort_decel_mps2: float, stop_margin_m: float, max_decel_mps2: float, delay_s: float,
                 reaction_s: float):
        self.comfort_decel_mps2, self.stop_margin_m, self.max_decel_mps2 = \
            comfort_decel_mps2, stop_margin_m, max_decel_mps2
        self.delay_s, self.reaction_s = delay_s, reaction_s
        self.stopping_for: str | None = None  # "red", "green" (a green ending before they arrive), or None
        self.approach_kmh = 0.0  # the speed they hold towards the line until they brake
        self._distance_m: float | None = None

    def update(self, display: Display, aim_kmh: float) -> bool:
        """Read a display; True while stopping for the light it shows.

        ``aim_kmh`` is the speed they are heading for. They judge their arrival at the
        faster of it and the speed read (a car pulling away will not crawl) on green, and
        when deciding to drive on towards a red they were stopping for; they decide to
        stop for a red at the speed read. Once they drive on, their arrival at the
        heading speed stays at least :data:`RELEASE_MARGIN_S` after the switch while the
        aim holds, so the decision does not flip back. From the moment they decide to stop they hold the speed they
        had then (``approach_kmh``, at most ``aim_kmh``) until they brake.
        """
        d, c, phase = display.light_distance_m, display.light_countdown_s, display.light_phase
        if phase not in ("red", "green") or d is None or c is None:
            self.stopping_for, self._distance_m = None, None
            return False
        if self._distance_m is not None and d > self._distance_m + NEW_LIGHT_JUMP_M:
            self.stopping_for = None  # the next light
        self._distance_m, was_stopping = d, self.stopping_for is not None
        v = display.speed_kmh / KMH_PER_MPS
        heading = max(v, aim_kmh / KMH_PER_MPS)
        arrival_s = d / v if v > 0 else math.inf
        heading_arrival_s = d / heading if heading > 0 else math.inf
        if phase == "red":
            if self.stopping_for is None:
                if arrival_s < c + COUNTDOWN_MARGIN_S and self._can_stop(display):
                    self.stopping_for = "red"
            elif display.speed_kmh >= RELEASE_MIN_KMH and heading_arrival_s > c + RELEASE_MARGIN_S:
                self.stopping_for = None
            else:
                self.stopping_for = "red"
        else:
            arrival_s = heading_arrival_s
            if self.stopping_for == "red":
                self.stopping_for = None  # it turned green: go
            if self.stopping_for is None:
                if arrival_s > c and self.required_decel_mps2(display) <= self.comfort_decel_mps2:
                    self.stopping_for = "green"
            elif arrival_s <= c:
                self.stopping_for = None  # they will make it after all
        if self.stopping_for is not None and not was_stopping:
            self.approach_kmh = min(float(display.speed_kmh), aim_kmh)
        return self.stopping_for is not None

    def _can_stop(self, display: Display) -> bool:
        """Whether full brake after their delay stops the car before the line."""
        v = display.speed_kmh / KMH_PER_MPS
        return v * self.delay_s + v * v / (2.0 * self.max_decel_mps2) <= display.light_distance_m

    def room_m(self, display: Display) -> float:
        """Distance left to where they aim to stand, less what the car covers at the speed
        read before their braking bites (``reaction_s``)."""
        return display.light_distance_m - self.stop_margin_m - self.reaction_s * display.speed_kmh / KMH_PER_MPS

    def required_decel_mps2(self, display: Display) -> float:
        """The constant deceleration that stops the car in the room left, v^2 / (2 room)."""
        v = display.speed_kmh / KMH_PER_MPS
        return v * v / (2.0 * max(self.room_m(display), 0.1))

    def braking_decel_mps2(self, display: Display) -> float:
        """While braking: the constant deceleration that stops the car where they aim to stand."""
        v = display.speed_kmh / KMH_PER_MPS
        return v * v / (2.0 * max(display.light_distance_m - self.stop_margin_m, 0.1))

    def stop_speed_kmh(self, display: Display) -> float:
        """The fastest speed from which they still stop in time, reacting and then braking at
        ``comfort_decel_mps2``: the v with ``v t + v^2 / (2 b) = d - margin``."""
        b, t = self.comfort_decel_mps2, self.reaction_s
        room = max(display.light_distance_m - self.stop_margin_m, 0.0)
        return b * (math.sqrt(t * t + 2.0 * room / b) - t) * KMH_PER_MPS


def target_band_kmh(display: Display, cruise_kmh: float, threshold_kmh: float) -> tuple[float, float, float]:
    """The speed a participant aims for and the band they accept around it, in km/h.

    Returns ``(aim, low, high)``: the advised marker and the drawn band; the marker
    +/- ``threshold_kmh`` when no band is drawn; their own ``cruise_kmh`` +/-
    ``threshold_kmh`` without advice.
    """
    aim = cruise_kmh if display.advised_kmh is None else float(display.advised_kmh)
    if display.advised_kmh is not None and display.band_low_kmh is not None and display.band_high_kmh is not None:
        return aim, float(display.band_low_kmh), float(display.band_high_kmh)
    return aim, aim - threshold_kmh, aim + threshold_kmh


def approach_band_kmh(display: Display, cruise_kmh: float, threshold_kmh: float, light: "LightRule",
                      stopping: bool) -> tuple[float, float, float]:
    """:func:`target_band_kmh`, or while stopping for a light, the speed they approach it at
    (``light.approach_kmh``) +/- ``threshold_kmh``, below the band's top."""
    aim, low, high = target_band_kmh(display, cruise_kmh, threshold_kmh)
    if not stopping:
        return aim, low, high
    hold = min(light.approach_kmh, high)
    return hold, hold - threshold_kmh, hold + min(threshold_kmh, max(high - hold, 0.0))


class KeyboardParticipant:
    """A relay operator at the arrow keys (Young & Meiry 1965), perceiving only the HUD.

    Parameters
    ----------
    params : KeyboardParticipantParams
    vehicle : VehicleParams
        For the road's limit (their cruise speed) and the car's full brake.
    mode : str
        The keyboard's mode, ``"ramp"`` or ``"lever"`` (:class:`KeyboardInput`).
    error_scale : float
        The band they accept is this many times wider about the marker, and their
        hysteresis and brake margin this many times larger (1: as drawn; a planted
        effect otherwise, docs/design.md §12.5).

    Attributes
    ----------
    keyboard : KeyboardInput
        The keyboard they press; its ramps or lever give the pedals.
    keys : tuple of bool
        (up, down) held at the last read.
    """

    name = "synthetic"

    def __init__(self, params: KeyboardParticipantParams, vehicle: VehicleParams, mode: str = "ramp",
                 error_scale: float = 1.0):
        self.params, self.vehicle = params, vehicle
        self.error_scale = check_error_scale(error_scale)
        self.keys = (False, False)
        self.keyboard = KeyboardInput(mode=mode, keys=lambda: self.keys)
        self.eyes = DelayedDisplay(params.delay_s)
        self.light = LightRule(params.comfort_decel_mps2, params.stop_margin_m, -vehicle.u_min_mps2, params.delay_s,
                               self._reaction_s(0.0))
        self.cruise_kmh = params.cruise_fraction * vehicle.v_max_mps * KMH_PER_MPS
        self.braking = False  # braking to stop for a light
        self._changed_s = -math.inf
        self._needle: deque[tuple[float, int]] = deque()  # (time seen, speed read)

    def read(self, frame: FrameInput) -> Pedals:
        seen = self.eyes.perceive(frame.time_s, frame.display)
        if seen is not None and seen.paused:
            seen = None  # a panel covers the HUD: hands off
        stopping = False
        if seen is not None:
            self._needle.append((frame.time_s, seen.speed_kmh))
            while self._needle[0][0] < frame.time_s - TREND_WINDOW_S - 1e-9:
                self._needle.popleft()
            self.light.reaction_s = self._reaction_s(seen.throttle)
            stopping = self.light.update(seen, target_band_kmh(seen, self.cruise_kmh, 0.0)[0])
        self.braking = stopping and (self.braking or seen.speed_kmh > self.light.stop_speed_kmh(seen))
        if self.keyboard.mode == "lever":
            self.keys = self._tap(seen, stopping, frame.time_s)
        else:
            self.keys = self._hold(seen, stopping, frame.time_s)
        return self.keyboard.read(frame)

    def _hold(self, d: Display | None, stopping: bool, now_s: float) -> tuple[bool, bool]:
        """Ramp mode: which keys to hold, switching no sooner than ``dwell_s`` after the last switch.

        Up below the band (or on "accelerate" inside it) until ``hysteresis_kmh`` back
        inside, but not while the needle rises faster than ``comfort_accel_mps2``; Down
        above the band by ``brake_margin_kmh`` until back inside it. Stopping for a
        light they hold their approach speed (:func:`approach_band_kmh`); braking for it
        (once faster than :meth:`LightRule.stop_speed_kmh`), never Up, and Down while
        faster than that speed.
        """
        up, down = self.keys
        want = (False, False)
        if d is not None:
            p, v, cue, f = self.params, d.speed_kmh, d.cue, self.error_scale
            low, high = self._band(d, stopping)
            if up:
                want_up = v < low + f * p.hysteresis_kmh or cue == "accelerate"
            else:
                want_up = v < low or (cue == "accelerate" and v <= high)
            want_up = want_up and cue != "ease off" and self._accelerating_mps2() < p.comfort_accel_mps2
            want_down = (v > high if down else v > high + f * p.brake_margin_kmh) and cue != "accelerate"
            if self.braking:
                cap = self.light.stop_speed_kmh(d)
                want_up = False
                want_down = v > 0 and (want_down or v > cap or (down and v > cap - f * p.hysteresis_kmh))
            want = (want_up and not want_down, want_down)
        if want != (up, down) and now_s - self._changed_s >= self.params.dwell_s - 1e-9:
            self._changed_s = now_s
            return want
        return up, down

    def _tap(self, d: Display | None, stopping: bool, now_s: float) -> tuple[bool, bool]:
        """Lever mode: one tap of Up or Down per ``dwell_s`` while outside the band, none inside.

        The speed is judged ``lead_s`` ahead from the needle's motion. Up not while the
        needle rises faster than ``comfort_accel_mps2``; Down from the throttle above the
        band, into the brake only above it by ``brake_margin_kmh``. Stopping for a light
        they hold their approach speed (:func:`approach_band_kmh`); once faster than
        :meth:`LightRule.stop_speed_kmh` they come off the throttle and tap the brake bar
        to within half a step of the level that, with the car's resistance, gives the
        deceleration that stops the car where they aim
        (:meth:`LightRule.braking_decel_mps2`; the bar's effect they learned in practice).
        """
        if self.keys != (False, False) or d is None or now_s - self._changed_s < self.params.dwell_s - 1e-9:
            return False, False  # a tap is one read long
        p, v = self.params, d.speed_kmh
        low, high = self._band(d, stopping)
        ahead = v + p.lead_s * self.needle_kmh_per_s()
        tap = None
        if ahead < low and d.cue != "ease off" and self._accelerating_mps2() < p.comfort_accel_mps2:
            tap = "up"
        elif ahead > high and d.cue != "accelerate" and (d.throttle > 0
                                                           or v > high + self.error_scale * p.brake_margin_kmh):
            tap = "down"
        if self.braking:
            tap = None
            if d.throttle > 0:
                tap = "down"
            elif v > 0:
                resisting = resistance_mps2(v / KMH_PER_MPS, self.vehicle)
                wanted = (self.light.braking_decel_mps2(d) - resisting) / -self.vehicle.u_min_mps2
                step = self.keyboard.lever_step
                if d.brake < wanted - step / 2:
                    tap = "down"
                elif d.brake > wanted + step / 2:
                    tap = "up"
        if tap is None:
            return False, False
        self._changed_s = now_s
        return tap == "up", tap == "down"

    def _band(self, d: Display, stopping: bool) -> tuple[float, float]:
        """The band they accept (:func:`approach_band_kmh`), ``error_scale`` times as wide about its aim."""
        aim, low, high = approach_band_kmh(d, self.cruise_kmh, self.params.threshold_kmh, self.light, stopping)
        if self.error_scale != 1.0:
            low, high = aim - self.error_scale * (aim - low), aim + self.error_scale * (high - aim)
        return low, high

    def _reaction_s(self, throttle: float) -> float:
        """How long, from what they read, until their brake gives their comfortable
        deceleration: their delay and a dwell, then the keys' travel from the throttle
        shown to that brake. The ramp springs the throttle back and ramps the brake in;
        on the lever every step is a tap, one per dwell (they count the brake's taps at
        half, the mean brake while they tap)."""
        p, keyboard = self.params, self.keyboard
        share = min(p.comfort_decel_mps2 / -self.vehicle.u_min_mps2, 1.0)
        if keyboard.mode == "lever":
            taps = math.ceil(throttle / keyboard.lever_step - 1e-9) + 0.5 * math.ceil(share / keyboard.lever_step)
            return p.delay_s + p.dwell_s * (1.0 + taps)
        return p.delay_s + p.dwell_s + share / keyboard.press

    def needle_kmh_per_s(self) -> float:
        """How fast the speed they read has changed over the last :data:`TREND_WINDOW_S`
        (0 until they have watched it for half that)."""
        if not self._needle:
            return 0.0
        (t0, v0), (t1, v1) = self._needle[0], self._needle[-1]
        return (v1 - v0) / (t1 - t0) if t1 - t0 >= TREND_WINDOW_S / 2 else 0.0

    def _accelerating_mps2(self) -> float:
        return self.needle_kmh_per_s() / KMH_PER_MPS

    def handle_event(self, event) -> str | None:
        return None

    def describe(self) -> dict:
        return {"device": "synthetic", "driver": "keyboard", "keyboard_mode": self.keyboard.mode,
                "params": asdict(self.params), **_scale_described(self.error_scale)}


class PedalParticipant:
    """A speed tracker at the pedals, perceiving only the HUD.

    Each frame, from the display of ``delay_s`` ago: the wanted net acceleration
    ``gain_per_s * (aim - speed)``, twice as firm for the part of the error outside the
    drawn band (they correct lazily inside the band, firmly outside it), within ``[-comfort_decel, comfort_accel]`` and
    bounded by the cue. Stopping for a light, the aim is their approach speed
    (:func:`approach_band_kmh`) until the stop takes ``comfort_decel_mps2``; from then on
    they brake, at least with the deceleration that stops the car in time, and below
    :data:`STANDSTILL_KMH` hold the brake at :data:`HOLD_MPS2`. To it they add
    the car's resistance at the speed read (Eq. 1), the pedal that holds a speed. The
    foot reaches that control through a first-order lag ``lag_s`` and adds
    Ornstein-Uhlenbeck noise of standard deviation ``error_scale * noise_mps2``; the sum,
    clipped to the car's bounds, goes on the pedals as :func:`study.lab.inputs.pedals_for`
    puts it.

    Parameters
    ----------
    params : PedalParticipantParams
    vehicle : VehicleParams
    rng : numpy.random.Generator
        The noise's stream.
    error_scale : float
        The noise's scale against ``noise_mps2`` (1: as drawn; a planted effect
        otherwise, docs/design.md §12.5). On the same stream the noise path is the
        unscaled one times this.
    """

    name = "synthetic"

    def __init__(self, params: PedalParticipantParams, vehicle: VehicleParams, rng: np.random.Generator,
                 error_scale: float = 1.0):
        self.params, self.vehicle, self.rng = params, vehicle, rng
        self.error_scale = check_error_scale(error_scale)
        self.sigma_mps2 = self.error_scale * params.noise_mps2  # the foot's noise
        self.eyes = DelayedDisplay(params.delay_s)
        self.light = LightRule(params.comfort_decel_mps2, params.stop_margin_m, -vehicle.u_min_mps2, params.delay_s,
                               params.delay_s + params.lag_s)
        self.cruise_kmh = params.cruise_fraction * vehicle.v_max_mps * KMH_PER_MPS
        self.wanted_mps2 = 0.0  # the applied control they aim for
        self.pedal_mps2 = 0.0  # where the lagged foot is
        self.noise_mps2 = float(rng.normal(0.0, self.sigma_mps2))
        self.braking = False  # braking to stop for a light

    def read(self, frame: FrameInput) -> Pedals:
        seen = self.eyes.perceive(frame.time_s, frame.display)
        if seen is not None:
            self.wanted_mps2 = 0.0 if seen.paused else self._wanted(seen)
        p, dt = self.params, frame.frame_s
        self.pedal_mps2 += (1.0 - math.exp(-dt / p.lag_s)) * (self.wanted_mps2 - self.pedal_mps2)
        decay = math.exp(-dt / p.correlation_s)
        kick = self.sigma_mps2 * math.sqrt(1.0 - decay * decay)
        self.noise_mps2 = decay * self.noise_mps2 + kick * float(self.rng.normal())
        control = float(np.clip(self.pedal_mps2 + self.noise_mps2, self.vehicle.u_min_mps2, self.vehicle.u_max_mps2))
        return pedals_for(control, self.vehicle)

    def _wanted(self, d: Display) -> float:
        """The applied control they aim for on seeing ``d``."""
        p = self.params
        aim, _, _ = target_band_kmh(d, self.cruise_kmh, 0.0)
        stopping = self.light.update(d, aim)
        aim, low, high = approach_band_kmh(d, self.cruise_kmh, 0.0, self.light, stopping)
        v = d.speed_kmh
        error_kmh = aim - v + max(low - v, 0.0) - max(v - high, 0.0)  # twice as firm outside the band
        net = min(max(p.gain_per_s * error_kmh / KMH_PER_MPS, -p.comfort_decel_mps2), p.comfort_accel_mps2)
        if d.cue == "ease off":
            net = min(net, 0.0)
        elif d.cue == "accelerate" and not stopping:
            net = max(net, 0.0)
        resisting = resistance_mps2(v / KMH_PER_MPS, self.vehicle)
        if not stopping:
            self.braking = False
            return net + resisting
        needed = self.light.required_decel_mps2(d)
        self.braking = self.braking or needed >= p.comfort_decel_mps2
        if v <= STANDSTILL_KMH and (self.braking or v == 0):
            return -HOLD_MPS2
        if self.braking:  # on the brake, not the throttle, until they stand
            return min(net + resisting, resisting - needed, 0.0)
        return net + resisting

    def handle_event(self, event) -> str | None:
        return None

    def describe(self) -> dict:
        return {"device": "synthetic", "driver": "pedal", "params": asdict(self.params),
                **_scale_described(self.error_scale)}


def _scale_described(error_scale: float) -> dict:
    """A planted error scale for a participant's description; nothing at 1 (as before there was one)."""
    return {} if error_scale == 1.0 else {"error_scale": error_scale}


def make_participant(kind: str, number: int, keyboard_mode: str, vehicle: VehicleParams, *,
                     seed: int = 0, error_scale: float = 1.0) -> InputSource:
    """Synthetic participant ``number`` of ``kind``, as an input source.

    Parameters
    ----------
    kind : str
        One of :data:`PARTICIPANT_KINDS`. ``keyboard`` and ``pedal`` perceive only the
        HUD (``frame.display``); ``perfect`` applies ``frame.advised_mps2`` exactly per
        control step (the reference).
    number : int
        The participant's number (>= 0); it fixes their parameters.
    keyboard_mode : str
        ``ramp`` or ``lever``: the keyboard a ``keyboard`` participant presses (checked,
        but unused, for the others).
    vehicle : VehicleParams
    seed : int
        With the number, the pedal noise's stream (a block's seed, say).
    error_scale : float
        In (0, :data:`MAX_ERROR_SCALE`]: the participant's errors this many times larger
        (a planted effect for testing an analysis, docs/design.md §12.5; see
        :class:`KeyboardParticipant` and :class:`PedalParticipant`). 1 is the participant
        as drawn. ``perfect`` has no errors to scale: only 1.

    Returns
    -------
    InputSource
        :class:`KeyboardParticipant`, :class:`PedalParticipant`, or for ``perfect`` a
        :class:`study.lab.inputs.SyntheticInput` of :class:`drivermodel.synthetic.PerfectDriver`.

    Raises
    ------
    InvalidField
        (a ``ValueError``) for an unknown kind or keyboard mode, a negative number or seed,
        or an error scale out of range (or other than 1 for ``perfect``).
    """
    require(kind in PARTICIPANT_KINDS, "kind", "one of " + ", ".join(PARTICIPANT_KINDS), kind)
    require(keyboard_mode in KEYBOARD_MODES, "keyboard_mode", "one of " + ", ".join(KEYBOARD_MODES), keyboard_mode)
    error_scale = check_error_scale(error_scale)
    if kind == "perfect":
        require(error_scale == 1.0, "error_scale", "1 for the perfect follower (it has no errors to scale)",
                error_scale)
        return SyntheticInput(PerfectDriver(), vehicle, per_frame=False, label="perfect")
    if kind == "keyboard":
        return KeyboardParticipant(KeyboardParticipantParams.draw(number), vehicle, keyboard_mode, error_scale)
    params = PedalParticipantParams.draw(number)
    require(isinstance(seed, (int, np.integer)) and seed >= 0, "seed", "an integer >= 0", seed)
    return PedalParticipant(params, vehicle, np.random.default_rng([int(number), PEDAL_NOISE_STREAM, int(seed)]),
                            error_scale)
