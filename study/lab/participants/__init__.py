"""Synthetic participants at the HUD: stand-ins for a person in the lab (docs/design.md §11.1).

The ``drivermodel`` drivers read the advised acceleration itself. A participant cannot.
They see the HUD, a :class:`study.lab.display.Display` rounded as drawn: the speed in
whole km/h, the advised-speed marker (looking ``preview_s`` ahead) and its tolerance
band, the cue (accelerate, hold, ease off, brake), the light's colour, whole-second countdown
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
  ``lead_s`` ahead from the needle's motion. A ``literal`` reader (``reading``) does
  instead what the cue says, whatever they judge of the band.
- ``pedal`` (:class:`PedalParticipant`): a speed tracker. It wants the net acceleration
  ``gain_per_s * (advised - speed)`` and applies it with the pedal that also overcomes
  the car's resistance at the speed it reads (learned in the practice block), through a
  first-order neuromuscular lag, with Ornstein-Uhlenbeck pedal noise.
- ``perfect``: applies the advice exactly per control step. It is the lab's ideal
  reference and the only one that reads ``advised_mps2``.

Both HUD participants use the cue as a person does (never accelerate on "ease off" or
"brake", never brake on "accelerate"), accelerate no harder than is comfortable, drive at a
speed of their own in a block without advice, and obey the light from what is drawn
(:class:`LightRule`). On red, when at the speed they read they would reach the stop line
before it turns green, they stop ``stop_margin_m`` before it, braking once the stop
takes their comfortable deceleration. On a green that ends before they arrive they stop
too if they can do so comfortably, and otherwise go on.

Each participant's parameters are drawn from the ranges in :mod:`.params`, seeded by the
participant's number (:meth:`KeyboardParticipantParams.draw`), so participant 7 is the
same person in every session.

An ``error_scale`` other than 1 plants an effect for testing an analysis (docs/design.md
§12.5): the same person, with errors larger by that factor. A pedal participant's foot
noise (``noise_mps2``) is that many times larger; a keyboard participant accepts a band
that many times wider about the marker (the drawn band, or their own threshold), and
releases and brakes that many times later (``hysteresis_kmh``, ``brake_margin_kmh``).
Their drawn parameters, perception and light rule are unchanged.

The package's modules: :mod:`.params` (the parameters' ranges, streams and
dataclasses), :mod:`.perception` (what a participant perceives: :class:`DelayedDisplay`,
:class:`LightRule` and the speed band they accept), :mod:`.keyboard` and :mod:`.pedal`
(the two HUD participants); here :func:`make_participant` builds one of any kind.
"""

import numpy as np

from drivermodel.synthetic import PerfectDriver
from sim.params import KMH_PER_MPS, VehicleParams
from sim.validation import require
from study.lab.inputs import KEYBOARD_MODES, InputSource, SyntheticInput
from study.lab.participants.keyboard import (DEFAULT_KEYBOARD_READING, KEYBOARD_READINGS, TREND_WINDOW_S,
                                             KeyboardParticipant)
from study.lab.participants.params import (COMMON_RANGES, KEYBOARD_RANGES, KEYBOARD_STREAM, MAX_ERROR_SCALE,
                                           PEDAL_NOISE_STREAM, PEDAL_RANGES, PEDAL_STREAM, KeyboardParticipantParams,
                                           ParticipantParams, PedalParticipantParams, check_error_scale)
from study.lab.participants.pedal import HOLD_MPS2, STANDSTILL_KMH, PedalParticipant
from study.lab.participants.perception import (COUNTDOWN_MARGIN_S, NEW_LIGHT_JUMP_M, RELEASE_MARGIN_S, RELEASE_MIN_KMH,
                                               DelayedDisplay, LightRule, approach_band_kmh, target_band_kmh)

__all__ = [
    "COMMON_RANGES", "COUNTDOWN_MARGIN_S", "DEFAULT_KEYBOARD_READING", "HOLD_MPS2", "KEYBOARD_RANGES",
    "KEYBOARD_READINGS", "KEYBOARD_STREAM", "KMH_PER_MPS",
    "MAX_ERROR_SCALE", "NEW_LIGHT_JUMP_M", "PARTICIPANT_KINDS", "PEDAL_NOISE_STREAM", "PEDAL_RANGES", "PEDAL_STREAM",
    "RELEASE_MARGIN_S", "RELEASE_MIN_KMH", "STANDSTILL_KMH", "TREND_WINDOW_S", "DelayedDisplay",
    "KeyboardParticipant", "KeyboardParticipantParams", "LightRule", "ParticipantParams", "PedalParticipant",
    "PedalParticipantParams", "approach_band_kmh", "check_error_scale", "make_participant", "target_band_kmh",
]

PARTICIPANT_KINDS = ("keyboard", "pedal", "perfect")


def make_participant(kind: str, number: int, keyboard_mode: str, vehicle: VehicleParams, *,
                     seed: int = 0, error_scale: float = 1.0,
                     reading: str = DEFAULT_KEYBOARD_READING) -> InputSource:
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
        as drawn. ``perfect`` has no errors to scale: only 1. Nor has a ``literal``
        reader, whose keys the cue moves rather than their band: only 1.
    reading : str
        How a ``keyboard`` participant reads the advice, one of :data:`KEYBOARD_READINGS`
        (checked, but unused, for the others).

    Returns
    -------
    InputSource
        :class:`KeyboardParticipant`, :class:`PedalParticipant`, or for ``perfect`` a
        :class:`study.lab.inputs.SyntheticInput` of :class:`drivermodel.synthetic.PerfectDriver`.

    Raises
    ------
    InvalidField
        (a ``ValueError``) for an unknown kind or keyboard mode, a negative number or seed,
        an unknown reading, or an error scale out of range (or other than 1 for ``perfect``
        or a ``literal`` reader).
    """
    require(kind in PARTICIPANT_KINDS, "kind", "one of " + ", ".join(PARTICIPANT_KINDS), kind)
    require(keyboard_mode in KEYBOARD_MODES, "keyboard_mode", "one of " + ", ".join(KEYBOARD_MODES), keyboard_mode)
    require(reading in KEYBOARD_READINGS, "reading", "one of " + ", ".join(KEYBOARD_READINGS), reading)
    error_scale = check_error_scale(error_scale)
    if kind == "keyboard" and reading == "literal":
        require(error_scale == 1.0, "error_scale", "1 for a literal reader (the cue, not their band, moves their keys)",
                error_scale)
    if kind == "perfect":
        require(error_scale == 1.0, "error_scale", "1 for the perfect follower (it has no errors to scale)",
                error_scale)
        return SyntheticInput(PerfectDriver(), vehicle, per_frame=False, label="perfect")
    if kind == "keyboard":
        return KeyboardParticipant(KeyboardParticipantParams.draw(number), vehicle, keyboard_mode, error_scale,
                                   reading)
    params = PedalParticipantParams.draw(number)
    require(isinstance(seed, (int, np.integer)) and seed >= 0, "seed", "an integer >= 0", seed)
    return PedalParticipant(params, vehicle, np.random.default_rng([int(number), PEDAL_NOISE_STREAM, int(seed)]),
                            error_scale)
