"""The keyboard participant: a relay operator at the arrow keys, perceiving only the HUD.

A three-mode relay (Up, nothing, Down) with a dead band (the drawn band, or its own
threshold without one), hysteresis and a minimum dwell between switches, pressing the
arrow keys of a real :class:`study.lab.inputs.KeyboardInput` in its ``ramp`` or
``lever`` mode (:class:`KeyboardParticipant`). They read the HUD in one of
:data:`KEYBOARD_READINGS`: judging the band themselves, or doing what the cue says
(docs/design.md §11.1).
"""

import math
from collections import deque
from dataclasses import asdict

import pygame

from sim.params import KMH_PER_MPS, VehicleParams
from sim.validation import require
from sim.vehicle import resistance_mps2
from study.lab.cue import SLOWING
from study.lab.display import Display
from study.lab.inputs import FrameInput, KeyboardInput, Pedals
from study.lab.participants.params import KeyboardParticipantParams, check_error_scale, scale_described
from study.lab.participants.perception import DelayedDisplay, LightRule, approach_band_kmh, target_band_kmh

TREND_WINDOW_S = 1.0
"""How far back a keyboard participant looks at the needle to judge its motion."""
KEYBOARD_READINGS = ("band", "literal")
"""How a keyboard participant reads the advice. ``band``: they judge the needle against
the drawn band themselves and take the cue only as a veto (never speed up on "ease off"
or "brake", never brake on "accelerate") and, on the ramp, as an urge to speed up inside
the band. ``literal``: they do what the cue says, "accelerate" more throttle, "ease off"
less throttle (never the brake), "brake" the brake, "hold" nothing, and judge the band
themselves only where no cue is drawn or, but for "brake", when stopping for a light."""
DEFAULT_KEYBOARD_READING = "band"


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
    reading : str
        How they read the advice, one of :data:`KEYBOARD_READINGS`.

    Attributes
    ----------
    keyboard : KeyboardInput
        The keyboard they press; its ramps or lever give the pedals.
    keys : tuple of bool
        (up, down) held at the last read.
    """

    name = "synthetic"

    def __init__(self, params: KeyboardParticipantParams, vehicle: VehicleParams, mode: str = "ramp",
                 error_scale: float = 1.0, reading: str = DEFAULT_KEYBOARD_READING):
        self.params, self.vehicle = params, vehicle
        self.error_scale = check_error_scale(error_scale)
        require(reading in KEYBOARD_READINGS, "reading", "one of " + ", ".join(KEYBOARD_READINGS), reading)
        self.reading = reading
        self.keys = (False, False)
        self.keyboard = KeyboardInput(mode=mode)
        self.eyes = DelayedDisplay(params.delay_s)
        self.light = LightRule(params.comfort_decel_mps2, params.stop_margin_m, -vehicle.u_min_mps2, params.delay_s,
                               self._reaction_s(0.0), params.anticipation_decel_mps2)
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
        keys = self._tap(seen, stopping, frame.time_s) if self.keyboard.mode == "lever" else \
            self._hold(seen, stopping, frame.time_s)
        self._press(keys)
        return self.keyboard.read(frame)

    def _press(self, keys: tuple[bool, bool]) -> None:
        """Press or release the arrow keys to hold ``keys`` (up, down), as key events to the
        keyboard, the way a person's reach it (:meth:`KeyboardInput.handle_event`)."""
        for key, now, before in zip((pygame.K_UP, pygame.K_DOWN), keys, self.keys):
            if now != before:
                self.keyboard.handle_event(pygame.event.Event(pygame.KEYDOWN if now else pygame.KEYUP, key=key))
        self.keys = keys

    def _hold(self, d: Display | None, stopping: bool, now_s: float) -> tuple[bool, bool]:
        """Ramp mode: which keys to hold, switching no sooner than ``dwell_s`` after the last switch.

        Up below the band (or on "accelerate" inside it) until ``hysteresis_kmh`` back
        inside, but not while the needle rises faster than ``comfort_accel_mps2``; Down
        above the band by ``brake_margin_kmh`` until back inside it. Stopping for a
        light they hold their approach speed (:func:`approach_band_kmh`) and, as the
        pedal participant does, no longer take "accelerate" (they do not speed up
        towards a light they have decided to stop at: taking it up to their approach
        band's top, they overshot it with each pulse and braked back down, hundreds of
        metres before a green they would not make; docs/design.md §11.1); braking for
        it (once faster than :meth:`LightRule.stop_speed_kmh`), never Up, and Down while
        faster than that speed. A ``literal`` reader, not stopping, holds Up on
        "accelerate" (as comfort allows), Down on "brake", and neither otherwise; stopping,
        Down on "brake" too.
        """
        up, down = self.keys
        want = (False, False)
        if d is not None:
            p, v, cue, f = self.params, d.speed_kmh, d.cue, self.error_scale
            if self._obeys_cue(d, stopping):
                want_up = cue == "accelerate" and self._accelerating_mps2() < p.comfort_accel_mps2
                want_down = cue == "brake"
            else:
                low, high = self._band(d, stopping)
                urged = cue == "accelerate" and not stopping  # no speeding up towards a light they stop for
                if up:
                    want_up = v < low + f * p.hysteresis_kmh or urged
                else:
                    want_up = v < low or (urged and v <= high)
                want_up = want_up and cue not in SLOWING and self._accelerating_mps2() < p.comfort_accel_mps2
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
        A ``literal`` reader, not stopping, taps Up on "accelerate" (as comfort allows),
        Down on "ease off" while on the throttle, Down on "brake" into the brake, and
        nothing on "hold", whatever they judge of the band; stopping, Down on "brake" too.
        """
        if self.keys != (False, False) or d is None or now_s - self._changed_s < self.params.dwell_s - 1e-9:
            return False, False  # a tap is one read long
        p, v = self.params, d.speed_kmh
        low, high = self._band(d, stopping)
        ahead = v + p.lead_s * self.needle_kmh_per_s()
        tap = None
        if self._obeys_cue(d, stopping):
            if d.cue == "accelerate" and self._accelerating_mps2() < p.comfort_accel_mps2:
                tap = "up"
            elif (d.cue == "ease off" and d.throttle > 0) or d.cue == "brake":
                tap = "down"
        elif ahead < low and d.cue not in SLOWING and self._accelerating_mps2() < p.comfort_accel_mps2:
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

    def _obeys_cue(self, d: Display, stopping: bool) -> bool:
        """Whether the cue alone moves their keys now: a ``literal`` reader's, while a cue
        is drawn and they are not stopping for a light, or when it says "brake" (which
        their stop needs too: stopping by their own rule alone, they hold their approach
        speed through it, into a car stopped at the light ahead that the cue brakes for)."""
        return self.reading == "literal" and d.cue is not None and (not stopping or d.cue == "brake")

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
                "params": asdict(self.params), **scale_described(self.error_scale),
                **({"reading": self.reading} if self.reading != DEFAULT_KEYBOARD_READING else {})}
