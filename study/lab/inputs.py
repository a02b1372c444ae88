"""Input sources behind one interface: keyboard, joystick/wheel/pedals, synthetic.

Every source gives pedal positions, throttle and brake in [0, 1], once per frame; the
vehicle's applied control is ``throttle * u_max + brake * u_min`` (:func:`applied_control`).
A source that loses its device returns ``None`` (the session pauses) until it returns.
Synthetic participants that read only the HUD (:mod:`study.lab.participants`) press
the keys of a :class:`KeyboardInput` or move pedals like a person would.
"""

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pygame

from sim.params import VehicleParams
from sim.validation import require
from study.lab.calibration import DeviceCalibration
from study.lab.display import Display

KEYBOARD_MODES = ("ramp", "lever")
DEFAULT_KEYBOARD_MODE = "lever"
"""The keyboard's mode when none is chosen: the latched lever, which measured best (24
synthetic keyboard participants per mode: more mpg in 7 of the 9 advice x condition cells,
within 0.25 mpg in the other two; docs/findings.md, issue 19)."""


@dataclass(frozen=True)
class Pedals:
    """Pedal positions, each in [0, 1]."""

    throttle: float
    brake: float


@dataclass(frozen=True)
class FrameInput:
    """What a source may know at a frame.

    Attributes
    ----------
    frame, time_s, frame_s : the frame's index, its time and its length.
    step, step_started : the control step and whether this frame begins it.
    advised_mps2 : the step's advised acceleration (0 without advice). Only the ``perfect``
        reference and the ``drivermodel`` drivers read it; a person cannot see it.
    speed_mps : the car's speed.
    display : Display or None
        The HUD frame drawn on the previous frame, as drawn (``None`` on the first): all
        a HUD participant (:mod:`study.lab.participants`) perceives.
    """

    frame: int
    time_s: float
    frame_s: float
    step: int
    step_started: bool
    advised_mps2: float
    speed_mps: float
    display: Display | None = None


def applied_control(pedals: Pedals, vehicle: VehicleParams) -> float:
    """The applied control u^f of pedal positions (linear in each pedal)."""
    return pedals.throttle * vehicle.u_max_mps2 + pedals.brake * vehicle.u_min_mps2


def pedals_for(control_mps2: float, vehicle: VehicleParams) -> Pedals:
    """The pedal positions that apply ``control_mps2`` (one pedal at a time)."""
    if control_mps2 >= 0:
        return Pedals(min(control_mps2 / vehicle.u_max_mps2, 1.0), 0.0)
    return Pedals(0.0, min(control_mps2 / vehicle.u_min_mps2, 1.0))


class InputSource(Protocol):
    name: str

    def read(self, frame: FrameInput) -> Pedals | None:
        """This frame's pedals, or ``None`` while the device is lost."""

    def handle_event(self, event) -> str | None:
        """React to a pygame event; returns ``"lost"`` or ``"returned"`` for device changes."""

    def describe(self) -> dict:
        """The device and its calibration, for the sidecar."""


UP_KEYS = frozenset((pygame.K_UP, pygame.K_w))
"""The keys that press the throttle (or raise the lever)."""
DOWN_KEYS = frozenset((pygame.K_DOWN, pygame.K_s))
"""The keys that press the brake (or lower the lever)."""


class KeyboardInput:
    """The arrow keys as pedals, in one of two modes (docs/design.md §11.5).

    The keys are read from the key events handed to :meth:`handle_event`, never from
    the keyboard's polled state, so that no press is lost between two frames: a person
    may tap a key faster than the frame rate.

    ``ramp``: Up (or W) ramps the throttle in at ``press_per_s`` while held, Down (or S)
    the brake; a released pedal springs back at ``release_per_s``. A key pressed and
    released within one frame ramps that frame.

    ``lever``: a latched lever. Each press of Up (each KEYDOWN) moves one held level in
    [-1, 1] up by ``lever_step``, each press of Down moves it down; level > 0 is the
    throttle, < 0 the brake, and nothing springs back, so a person can hold a small,
    steady pedal without holding a key. Held keys do not repeat (:meth:`start`).

    Parameters
    ----------
    press_per_s, release_per_s : float
        Ramp rates of ``ramp`` mode (pedal travel per second), > 0.
    mode : str
        ``"ramp"`` or ``"lever"``.
    lever_step : float
        The lever's step per press, in (0, 1].

    Raises
    ------
    InvalidField
        (a ``ValueError``) for a mode or rate outside the above.
    """

    name = "keyboard"

    def __init__(self, press_per_s: float = 1.5, release_per_s: float = 3.0, mode: str = "ramp",
                 lever_step: float = 0.1):
        require(mode in KEYBOARD_MODES, "mode", "one of " + ", ".join(KEYBOARD_MODES), mode)
        require(press_per_s > 0, "press_per_s", "a number > 0", press_per_s)
        require(release_per_s > 0, "release_per_s", "a number > 0", release_per_s)
        require(0 < lever_step <= 1, "lever_step", "a step in (0, 1]", lever_step)
        self.press, self.release, self.mode, self.lever_step = press_per_s, release_per_s, mode, lever_step
        self.throttle = self.brake = 0.0
        self.level = 0.0  # the lever's level in [-1, 1] (lever mode)
        self._down: set[int] = set()  # the pedal keys held now
        self._presses = {UP_KEYS: 0, DOWN_KEYS: 0}  # KEYDOWNs since the last read

    @staticmethod
    def start() -> None:
        """Turn key repeat off (pygame's default, set again in case something turned it on):
        a held key is one press of the lever, and a repeat would be another."""
        pygame.key.set_repeat()

    def handle_event(self, event) -> str | None:
        """A pedal key's KEYDOWN or KEYUP; a lost focus releases every key (no KEYUP may follow)."""
        if event.type == pygame.WINDOWFOCUSLOST:
            self._down.clear()
        elif event.type in (pygame.KEYDOWN, pygame.KEYUP) and event.key in UP_KEYS | DOWN_KEYS:
            if event.type == pygame.KEYUP:
                self._down.discard(event.key)
            elif event.key not in self._down:  # a key already down (a repeat) is no new press
                self._down.add(event.key)
                self._presses[UP_KEYS if event.key in UP_KEYS else DOWN_KEYS] += 1
        return None

    def read(self, frame: FrameInput) -> Pedals:
        up_presses, down_presses = self._presses[UP_KEYS], self._presses[DOWN_KEYS]
        self._presses = {UP_KEYS: 0, DOWN_KEYS: 0}
        if self.mode == "lever":
            # rounded so that steps of 0.1 land on 0.3, not 0.30000000000000004
            level = self.level + (up_presses - down_presses) * self.lever_step
            self.level = round(min(max(level, -1.0), 1.0), 12)
            self.throttle, self.brake = max(self.level, 0.0), max(-self.level, 0.0)
        else:
            up = up_presses > 0 or bool(self._down & UP_KEYS)
            down = down_presses > 0 or bool(self._down & DOWN_KEYS)
            self.throttle = self._ramp(self.throttle, up, frame.frame_s)
            self.brake = self._ramp(self.brake, down, frame.frame_s)
        return Pedals(self.throttle, self.brake)

    def _ramp(self, value: float, pressed: bool, dt: float) -> float:
        return min(value + self.press * dt, 1.0) if pressed else max(value - self.release * dt, 0.0)

    def describe(self) -> dict:
        return {"device": "keyboard", "mode": self.mode, "press_per_s": self.press, "release_per_s": self.release,
                "lever_step": self.lever_step}


class JoystickInput:
    """A joystick, wheel or pedal set, read through its calibration.

    Parameters
    ----------
    joystick : pygame joystick
    calibration : DeviceCalibration
    """

    name = "joystick"

    def __init__(self, joystick, calibration: DeviceCalibration):
        self.joystick, self.calibration = joystick, calibration
        self.guid = joystick.get_guid()
        self.connected = True

    def read(self, frame: FrameInput) -> Pedals | None:
        if not self.connected:
            return None
        axes = [self.joystick.get_axis(i) for i in range(self.joystick.get_numaxes())]
        return Pedals(*self.calibration.positions(axes))

    def handle_event(self, event) -> str | None:
        if event.type == pygame.JOYDEVICEREMOVED and event.instance_id == self.joystick.get_instance_id():
            self.connected = False
            return "lost"
        if event.type == pygame.JOYDEVICEADDED and not self.connected:
            candidate = pygame.joystick.Joystick(event.device_index)
            if candidate.get_guid() == self.guid:
                self.joystick, self.connected = candidate, True
                return "returned"
        return None

    def describe(self) -> dict:
        return {"device": "joystick", "name": self.joystick.get_name(), "guid": self.guid,
                "calibration": self.calibration.to_json()}


class SyntheticInput:
    """A synthetic driver from ``drivermodel`` at the pedals.

    A driver defined per control step (``markov``) is asked once at the start of each
    step and holds its pedals through it; one defined in continuous time (``human``) is
    asked every frame.
    """

    name = "synthetic"

    def __init__(self, driver, vehicle: VehicleParams, per_frame: bool, label: str):
        self.driver, self.vehicle, self.per_frame, self.label = driver, vehicle, per_frame, label
        self._held = Pedals(0.0, 0.0)

    def read(self, frame: FrameInput) -> Pedals:
        if self.per_frame or frame.step_started:
            counter = frame.frame if self.per_frame else frame.step
            control = self.driver.applied_control(counter, frame.advised_mps2, frame.speed_mps)
            self._held = pedals_for(float(np.clip(control, self.vehicle.u_min_mps2, self.vehicle.u_max_mps2)),
                                    self.vehicle)
        return self._held

    def handle_event(self, event) -> str | None:
        return None

    def describe(self) -> dict:
        return {"device": "synthetic", "driver": self.label}
