"""``driverloop session``, ``driverloop calibrate`` and ``driverloop recover``."""

import math
import os
from pathlib import Path

import numpy as np
import pygame

from study.errors import InputError
from study.subcommand import add_subcommand
from study.lab.calibration import DEFAULT_FILE, calibrate_from_samples, save_calibration
from study.lab.hud import Hud
from study.lab.live import LiveSettings
from study.lab.protocol import load_protocol
from study.lab.recorder import recover
from study.lab.session import SessionOptions, run_session

SESSION_EXAMPLES = """examples:
  driverloop session --participant P07 --input joystick --out lab-data
  driverloop session --participant P01 --protocol my-protocol.toml --input keyboard --out lab-data
  driverloop session --participant P99 --headless --synthetic markov:over-correcting --duration 120 --out /tmp/ci
  driverloop session --participant P98 --headless --synthetic human --realtime --screenshot shots --out /tmp/ci
"""


def add_session_parser(subparsers) -> None:
    p = add_subcommand(
        subparsers, "session", help="run a lab session with a participant (or headless, with a synthetic driver)",
        description="Run the protocol's blocks in the participant's counterbalanced order, record them in a "
                    "BIDS-style folder and write the participant's fitted profile.",
        examples=SESSION_EXAMPLES, run=run_session_command)
    p.add_argument("--participant", required=True, help="participant id with a number, e.g. P07")
    p.add_argument("--session", type=int, default=1, help="session number (default 1)")
    p.add_argument("--protocol", help="protocol TOML (default: the shipped default protocol)")
    p.add_argument("--headless", action="store_true", help="no window: SDL dummy drivers (needs --synthetic)")
    p.add_argument("--synthetic", help="a synthetic driver at the pedals: markov:PROFILE or human")
    p.add_argument("--input", dest="input_kind", choices=("keyboard", "joystick"), default="keyboard")
    p.add_argument("--device", type=int, default=0, help="joystick index (default 0)")
    p.add_argument("--calibration", type=Path, default=DEFAULT_FILE, help=f"calibration file (default {DEFAULT_FILE})")
    p.add_argument("--duration", type=float, help="override every block's duration (s)")
    p.add_argument("--realtime", action="store_true", help="headless: pace frames in real time (default: fast)")
    p.add_argument("--screenshot", type=Path, help="save HUD screenshots (PNG) into this folder")
    p.add_argument("--screenshot-every", type=float, default=20.0, help="simulated seconds between screenshots")
    p.add_argument("--window", default="1280x720", help="window size WxH (default 1280x720)")
    p.add_argument("--fullscreen", action="store_true")
    p.add_argument("--speed-noise", type=float, default=0.0,
                   help="noise of the simulated speed sensor (m/s); > 0 measures the error with the Kalman filter")
    p.add_argument("--out", type=Path, required=True, help="root folder of the recordings")


def run_session_command(args) -> int:
    if args.headless and not args.synthetic:
        raise InputError("--headless: needs --synthetic markov:PROFILE or human (nobody is at the pedals)")
    if args.synthetic and not (args.synthetic == "human" or args.synthetic.startswith("markov:")):
        raise InputError(f"--synthetic {args.synthetic!r}: expected markov:PROFILE or human")
    if args.duration is not None and not args.duration > 0:
        raise InputError(f"--duration: expected a number > 0, got {args.duration}")
    if args.session < 1:
        raise InputError(f"--session: expected an integer >= 1, got {args.session}")
    if not args.speed_noise >= 0:
        raise InputError(f"--speed-noise: expected a number >= 0, got {args.speed_noise}")
    try:
        width, height = (int(x) for x in args.window.lower().split("x"))
    except ValueError:
        raise InputError(f"--window {args.window!r}: expected WxH, e.g. 1280x720") from None
    if not args.headless and not os.environ.get("DISPLAY") and os.environ.get("SDL_VIDEODRIVER") != "dummy":
        raise InputError("no display: run with --headless --synthetic ..., or under a display (or Xvfb)")
    protocol = load_protocol(args.protocol)
    live = LiveSettings(realtime=args.realtime or not args.headless, speed_noise_mps=args.speed_noise,
                        screenshot_dir=args.screenshot, screenshot_every_s=args.screenshot_every,
                        population_profile=protocol.population_profile,
                        planner_settings=protocol.planner_settings)
    result = run_session(SessionOptions(
        participant=args.participant, session=args.session, out=args.out, protocol=protocol,
        protocol_source=args.protocol or "default", headless=args.headless, synthetic=args.synthetic,
        input_kind=args.input_kind, device=args.device, calibration_file=args.calibration,
        duration_s=args.duration, live=live, window=(width, height), fullscreen=args.fullscreen))
    print(f"participant {args.participant}, session {args.session}, counterbalancing group {result.group}: "
          f"{result.folder}")
    print(f"{'run':>4} {'block':<14} {'condition':<13} {'status':<9} {'mpg':>7} {'distance_m':>11} "
          f"{'rms_err':>8} {'late':>5} {'dropped':>8} {'p99_ms':>7}")
    for b in result.blocks:
        mpg = f"{b.mpg:.2f}" if math.isfinite(b.mpg) else "-"
        rms = f"{b.rms_error_mps2:.3f}" if math.isfinite(b.rms_error_mps2) else "-"
        print(f"{b.run:>4} {b.name:<14} {b.condition:<13} {b.status:<9} {mpg:>7} {b.distance_m:>11.0f} {rms:>8} "
              f"{b.late_solves:>5} {b.dropped_frames:>8} {b.frame_ms_p99:>7.1f}")
    if result.profile_path is not None:
        print(f"fitted profile: {result.profile_path}")
    return 0 if all(b.status == "complete" for b in result.blocks) else 1


def add_recover_parser(subparsers) -> None:
    p = add_subcommand(
        subparsers, "recover", help="close runs that a crash left unfinished, marked aborted",
        description="Drop the partial last line of each file of an interrupted run and mark its sidecar "
                    "'aborted', so that driverloop fit can read it.",
        examples="examples:\n  driverloop recover lab-data/sub-P07/ses-1\n", run=run_recover)
    p.add_argument("path", type=Path, help="a session folder (or any folder above it), or one run's file")


def run_recover(args) -> int:
    if not args.path.exists():
        raise InputError(f"{args.path}: no such file or folder")
    changed = recover(args.path)
    for sidecar in changed:
        print(f"recovered {sidecar} (aborted)")
    if not changed:
        print(f"{args.path}: no unfinished runs")
    return 0


def add_calibrate_parser(subparsers) -> None:
    p = add_subcommand(
        subparsers, "calibrate", help="calibrate pedals or a joystick",
        description="Walk the participant through releasing every pedal, then pressing the throttle and the brake "
                    "fully; store the result for the device's GUID.",
        examples="examples:\n  driverloop calibrate\n  driverloop calibrate --device 1 --calibration lab/calibration.json\n", run=run_calibrate)
    p.add_argument("--device", type=int, default=0, help="joystick index (default 0)")
    p.add_argument("--calibration", type=Path, default=DEFAULT_FILE, help=f"calibration file (default {DEFAULT_FILE})")
    p.add_argument("--deadzone", type=float, default=0.05, help="share of pedal travel read as released")


def run_calibrate(args) -> int:
    pygame.init()
    pygame.joystick.init()
    if pygame.joystick.get_count() <= args.device:
        raise InputError(f"--device {args.device}: {pygame.joystick.get_count()} joystick(s) connected")
    joystick = pygame.joystick.Joystick(args.device)
    hud = Hud((900, 500))
    poses = {}
    for pose, words in (("released", "Release every pedal"), ("throttle", "Press the THROTTLE fully and hold it"),
                        ("brake", "Press the BRAKE fully and hold it")):
        samples = _sample_pose(hud, joystick, words)
        if samples is None:
            pygame.quit()
            print("calibration cancelled")
            return 1
        poses[pose] = samples
    calibration = calibrate_from_samples(np.array(poses["released"]), np.array(poses["throttle"]),
                                         np.array(poses["brake"]), args.deadzone)
    save_calibration(args.calibration, joystick.get_guid(), calibration)
    pygame.quit()
    print(f"calibrated {joystick.get_name()} ({joystick.get_guid()}): throttle axis {calibration.throttle.axis}, "
          f"brake axis {calibration.brake.axis}; wrote {args.calibration}")
    return 0


def _sample_pose(hud, joystick, words: str):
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
