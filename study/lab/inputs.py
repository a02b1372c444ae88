"""Input sources behind one interface: keyboard, joystick/wheel/pedals, synthetic.

Every source gives pedal positions, throttle and brake in [0, 1], once per frame; the
vehicle's applied control is ``throttle * u_max + brake * u_min`` (:func:`applied_control`).
A source that loses its device returns ``None`` (the session pauses) until it returns.
"""

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pygame

from sim.params import VehicleParams
from study.lab.calibration import DeviceCalibration


@dataclass(frozen=True)
class Pedals:
    """Pedal positions, each in [0, 1]."""

    throttle: float
    brake: float


@dataclass(frozen=True)
class FrameInput:
    """What a source may know at a frame: time, the advice shown, the car's speed."""

    frame: int
    time_s: float
    frame_s: float
    step: int
    step_started: bool
    advised_mps2: float
    speed_mps: float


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


class KeyboardInput:
    """Up arrow (or W) ramps the throttle, down arrow (or S) the brake; released pedals spring back."""

    name = "keyboard"

    def __init__(self, press_per_s: float = 1.5, release_per_s: float = 3.0):
        self.press, self.release = press_per_s, release_per_s
        self.throttle = self.brake = 0.0

    def read(self, frame: FrameInput) -> Pedals:
        keys = pygame.key.get_pressed()
        up = keys[pygame.K_UP] or keys[pygame.K_w]
        down = keys[pygame.K_DOWN] or keys[pygame.K_s]
        self.throttle = self._ramp(self.throttle, up, frame.frame_s)
        self.brake = self._ramp(self.brake, down, frame.frame_s)
        return Pedals(self.throttle, self.brake)

    def _ramp(self, value: float, pressed: bool, dt: float) -> float:
        return min(value + self.press * dt, 1.0) if pressed else max(value - self.release * dt, 0.0)

    def handle_event(self, event) -> str | None:
        return None

    def describe(self) -> dict:
        return {"device": "keyboard", "press_per_s": self.press, "release_per_s": self.release}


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
