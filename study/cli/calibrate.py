"""``driverloop calibrate``: calibrate pedals or a joystick (:mod:`study.lab.calibration`)."""

import numpy as np
import pygame

from study.cli._outputs import path_argument
from study.cli._subcommand import add_subcommand
from study.errors import InputError
from study.lab.calibration import (DEFAULT_FILE, MAX_DEVICE, CalibrationError, calibrate_from_samples, sample_pose,
                                   save_calibration)
from study.lab.hud import Hud


def add_parser(subparsers) -> None:
    p = add_subcommand(
        subparsers, "calibrate", help="calibrate pedals or a joystick",
        description="Walk the participant through releasing every pedal, then pressing the throttle and the brake "
                    "fully; store the result for the device's GUID.",
        examples="examples:\n  driverloop calibrate\n  driverloop calibrate --device 1 --calibration lab/calibration.json\n", run=run)
    p.add_argument("--device", type=int, default=0, help="joystick index (default 0)")
    p.add_argument("--calibration", type=path_argument, default=DEFAULT_FILE, help=f"calibration file (default {DEFAULT_FILE})")
    p.add_argument("--deadzone", type=float, default=0.05, help="share of pedal travel read as released")


def run(args) -> int:
    if not 0 <= args.deadzone < 0.5:
        raise InputError(f"--deadzone: expected a share of pedal travel in [0, 0.5), got {args.deadzone}")
    if not 0 <= args.device <= MAX_DEVICE:
        raise InputError(f"--device: expected a joystick index from 0 to {MAX_DEVICE}, got {args.device}")
    pygame.init()
    pygame.joystick.init()
    if pygame.joystick.get_count() <= args.device:
        raise InputError(f"--device {args.device}: {pygame.joystick.get_count()} joystick(s) connected")
    joystick = pygame.joystick.Joystick(args.device)
    name, guid = joystick.get_name(), joystick.get_guid()
    hud = Hud((900, 500))
    poses = {}
    try:
        for pose, words in (("released", "Release every pedal"),
                            ("throttle", "Press the THROTTLE fully and hold it"),
                            ("brake", "Press the BRAKE fully and hold it")):
            samples = sample_pose(hud, joystick, words)
            if samples is None:  # Esc: the participant's choice, like Esc in a session (exit 0)
                print("calibration cancelled: nothing was stored")
                return 0
            poses[pose] = samples
    finally:
        pygame.quit()
    try:
        calibration = calibrate_from_samples(np.array(poses["released"]), np.array(poses["throttle"]),
                                             np.array(poses["brake"]), args.deadzone)
    except CalibrationError as exc:
        raise InputError(f"calibrating {name}: {exc}") from None
    try:
        save_calibration(args.calibration, guid, calibration)
    except ValueError as exc:
        raise InputError(f"--calibration {exc}") from None
    print(f"calibrated {name} ({guid}): throttle axis {calibration.throttle.axis}, "
          f"brake axis {calibration.brake.axis}; wrote {args.calibration}")
    return 0
