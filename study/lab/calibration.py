"""Pedal and joystick calibration, stored per device GUID in a JSON file.

A calibration maps raw axis values to pedal positions: each pedal has an axis, its
released and fully pressed raw values (their order gives the inversion), and a deadzone
near release. :func:`calibrate_from_samples` derives one from axis samples taken while
the participant releases everything, then presses each pedal fully, which is what
``driverloop calibrate`` walks them through.
"""

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pygame

from sim.files import write_json_atomically
from sim.validation import InvalidField, require

DEFAULT_FILE = Path.home() / ".config" / "driverloop" / "calibration.json"


@dataclass(frozen=True)
class AxisCalibration:
    """One pedal: its axis and raw values when released and fully pressed."""

    axis: int
    released: float
    pressed: float

    def __post_init__(self):
        require(self.axis >= 0, "axis", "an axis index >= 0", self.axis)
        require(abs(self.pressed - self.released) > 1e-3, "pressed", "a value away from the released one",
                (self.released, self.pressed))

    def position(self, raw: float, deadzone: float) -> float:
        """Pedal position in [0, 1]; the first ``deadzone`` of travel reads as released."""
        x = (raw - self.released) / (self.pressed - self.released)
        x = (x - deadzone) / (1.0 - deadzone)
        return float(min(max(x, 0.0), 1.0))


@dataclass(frozen=True)
class DeviceCalibration:
    """A device's throttle and brake calibration."""

    throttle: AxisCalibration
    brake: AxisCalibration
    deadzone: float = 0.05

    def __post_init__(self):
        require(0.0 <= self.deadzone < 0.5, "deadzone", "a number in [0, 0.5)", self.deadzone)
        require(self.throttle.axis != self.brake.axis, "brake.axis", "a different axis from the throttle's",
                self.brake.axis)

    def positions(self, axes: list[float]) -> tuple[float, float]:
        """Throttle and brake positions in [0, 1] from raw axis values."""
        return (self.throttle.position(axes[self.throttle.axis], self.deadzone),
                self.brake.position(axes[self.brake.axis], self.deadzone))

    def to_json(self) -> dict:
        return {"throttle": vars(self.throttle), "brake": vars(self.brake), "deadzone": self.deadzone}

    @classmethod
    def from_json(cls, doc: dict) -> "DeviceCalibration":
        return cls(AxisCalibration(**doc["throttle"]), AxisCalibration(**doc["brake"]), doc.get("deadzone", 0.05))


class CalibrationError(ValueError):
    """Samples that do not calibrate a device (a pedal that did not move); one line."""


MIN_TRAVEL = 0.05
"""The least change of a pedal's axis, between released and pressed, that counts as movement
(raw axes run from -1 to 1)."""


def calibrate_from_samples(released: np.ndarray, throttle_pressed: np.ndarray, brake_pressed: np.ndarray,
                           deadzone: float = 0.05) -> DeviceCalibration:
    """A calibration from raw axis samples (rows: samples, columns: axes) of the three poses.

    The throttle's axis is the one that moved most when the throttle was pressed, the
    brake's the one that moved most (other than the throttle's) when the brake was.

    Raises
    ------
    CalibrationError
        The device has fewer than two axes, or a pedal moved no axis by :data:`MIN_TRAVEL`.
    """
    rest = np.median(np.atleast_2d(released), axis=0)
    throttle = np.median(np.atleast_2d(throttle_pressed), axis=0)
    brake = np.median(np.atleast_2d(brake_pressed), axis=0)
    if rest.size < 2 or throttle.shape != rest.shape or brake.shape != rest.shape:
        raise CalibrationError(f"the device has {rest.size} axes; the throttle and the brake need two")
    t_axis = int(np.argmax(np.abs(throttle - rest)))
    moved = np.abs(brake - rest)
    moved[t_axis] = -1.0
    b_axis = int(np.argmax(moved))
    for pedal, travel in (("throttle", abs(throttle[t_axis] - rest[t_axis])), ("brake", moved[b_axis])):
        if not travel >= MIN_TRAVEL:
            raise CalibrationError(f"the {pedal} did not move any axis (the largest change was {max(travel, 0):.3f}, "
                                   f"at least {MIN_TRAVEL} is needed): press it fully while the samples are taken, "
                                   "and calibrate again")
    return DeviceCalibration(AxisCalibration(t_axis, float(rest[t_axis]), float(throttle[t_axis])),
                             AxisCalibration(b_axis, float(rest[b_axis]), float(brake[b_axis])), deadzone)


def load_calibrations(path: Path) -> dict[str, DeviceCalibration]:
    """Calibrations by device GUID; a missing file is no calibrations yet.

    Raises
    ------
    ValueError
        One line naming the file and the device or field at fault.
    """
    path = Path(path)
    if not path.exists():
        return {}
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not JSON ({exc})") from None
    except (OSError, UnicodeDecodeError, RecursionError) as exc:
        raise ValueError(f"{path}: cannot read the calibration file ({type(exc).__name__})") from None
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: expected an object of device GUIDs")
    out = {}
    for guid, entry in doc.items():
        try:
            out[guid] = DeviceCalibration.from_json(entry)
        except InvalidField as exc:
            raise ValueError(f"{path}: device {guid}: {exc}") from None
        except (KeyError, TypeError) as exc:
            raise ValueError(f"{path}: device {guid}: expected throttle and brake with axis, released, pressed "
                             f"({type(exc).__name__}: {exc})") from None
    return out


def save_calibration(path: Path, guid: str, calibration: DeviceCalibration) -> None:
    """Store one device's calibration, keeping the others (the file is replaced atomically).

    Raises
    ------
    ValueError
        The existing file cannot be read (as :func:`load_calibrations`).
    """
    path = Path(path)
    doc = {g: c.to_json() for g, c in load_calibrations(path).items()}
    doc[guid] = calibration.to_json()
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomically(path, doc, indent=2, allow_nan=False)


MAX_DEVICE = 63
"""The highest joystick index."""


def sample_pose(hud, joystick, words: str):
    """Axis samples over one second after the participant presses SPACE (None on Esc)."""
    clock = pygame.time.Clock()
    while True:
        hud.screen_with_text("Calibration", [words, "then press SPACE"], "Esc cancels")
        hud.present()
        for event in pygame.event.get():
            if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE):
                return None
            if event.type == pygame.KEYDOWN and event.key == pygame.K_SPACE:
                samples = []
                for _ in range(30):
                    pygame.event.pump()
                    samples.append([joystick.get_axis(i) for i in range(joystick.get_numaxes())])
                    clock.tick(30)
                return samples
        clock.tick(30)
