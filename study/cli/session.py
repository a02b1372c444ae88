"""``driverloop session``: a lab session with a participant, or headless with a synthetic driver."""

import math
import os
import re
from dataclasses import replace
from pathlib import Path

from drivermodel.profile import ProfileError, load_profile
from sim.fuel_models import NOT_AVAILABLE
from study.cli._outputs import output_folder, path_argument
from study.cli._subcommand import add_subcommand
from study.errors import InputError, shown
from study.lab.answering import AnswerScript, load_answer_script
from study.lab.calibration import DEFAULT_FILE, MAX_DEVICE
from study.lab.inputs import DEFAULT_KEYBOARD_MODE, KEYBOARD_MODES
from study.lab.live import LiveSettings
from study.lab.participants import DEFAULT_KEYBOARD_READING, KEYBOARD_READINGS, PARTICIPANT_KINDS
from study.lab.protocol import check_duration, load_protocol
from study.lab.session import SessionOptions, calibrated_joystick, error_scales, run_session
from study.recording.bids import enclosing_participant_folder, session_label
from study.recording.protocol import ADVICE_MODES, MAX_BLOCK_S, participant_number

EXAMPLES = """examples:
  driverloop session --participant P07 --input joystick --out lab-data
  driverloop session --participant P01 --protocol my-protocol.toml --input keyboard --out lab-data
  driverloop session --participant P99 --headless --synthetic markov:over-correcting --duration 120 --out /tmp/ci
  driverloop session --participant P98 --headless --synthetic human --realtime --screenshot shots --out /tmp/ci
  driverloop session --participant P03 --headless --synthetic keyboard --keyboard-mode lever --duration 60 --out /tmp/ci
  driverloop session --participant P02 --headless --synthetic pedal --advice legacy --duration 60 --out /tmp/ci
  driverloop session --participant P05 --headless --synthetic pedal --error-scale paper-smpc=5 --duration 30 --out /tmp/ci
  driverloop session --participant P06 --headless --synthetic pedal --answers answers.toml --duration 30 --out /tmp/ci
"""
MIN_WINDOW, MAX_WINDOW = (640, 360), (7680, 4320)
"""The smallest window the HUD lays out in, and the largest (8K), in pixels."""
MAX_SPEED_NOISE_MPS = 5.0
"""The noisiest speed sensor simulated (m/s); a real one is within a few tenths."""
MIN_SCREENSHOT_EVERY_S = 0.1
"""The shortest interval between screenshots (simulated s): six frames."""
SYNTHETIC_FORM = "keyboard, pedal, perfect, human or markov:PROFILE"


def add_parser(subparsers) -> None:
    p = add_subcommand(
        subparsers, "session", help="run a lab session with a participant (or headless, with a synthetic driver)",
        description="Run the protocol's blocks in the participant's counterbalanced order, record them in a "
                    "BIDS-style folder and write the participant's fitted profile.",
        examples=EXAMPLES, run=run)
    p.add_argument("--participant", required=True,
                   help="participant id: 1-64 ASCII letters and digits, with a number, e.g. P07")
    p.add_argument("--session", type=int, default=1, help="session number, 1 to 999 (default 1)")
    p.add_argument("--protocol", help="protocol TOML (default: the shipped default protocol)")
    p.add_argument("--headless", action="store_true", help="no window: SDL dummy drivers (needs --synthetic)")
    p.add_argument("--synthetic", help="a synthetic driver at the pedals: keyboard, pedal or perfect (HUD "
                                       "participants who see only the screen; perfect follows the advice exactly), "
                                       "human or markov:PROFILE")
    p.add_argument("--input", dest="input_kind", choices=("keyboard", "joystick"), default="keyboard")
    p.add_argument("--keyboard-mode", default=DEFAULT_KEYBOARD_MODE,
                   help="the keyboard's pedals: lever (each press steps a held level) or ramp (a held key ramps the "
                        "pedal, released it springs back); for a person and for --synthetic keyboard (default "
                        f"{DEFAULT_KEYBOARD_MODE}, which measured best)")
    add_reading_argument(p)
    p.add_argument("--advice", help="how advice is shown: followable (the plan's speed ahead, a band, a steady cue; "
                                    "learns the participant's bins and response), planned (the marker the plan decides for a "
                                    "participant who tracks it, with the same band, cue and learning) or legacy "
                                    "(default: the protocol's advice key)")
    p.add_argument("--device", type=int, default=0, help="joystick index (default 0)")
    p.add_argument("--calibration", type=path_argument, default=DEFAULT_FILE, help=f"calibration file (default {DEFAULT_FILE})")
    p.add_argument("--duration", type=float, help="override every block's duration (s, at most 3600)")
    p.add_argument("--realtime", action="store_true", help="headless: pace frames in real time (default: fast)")
    p.add_argument("--screenshot", type=path_argument, help="save HUD screenshots (PNG) into this folder")
    p.add_argument("--screenshot-every", type=float, default=20.0,
                   help="simulated seconds between screenshots, 0.1 to 3600 (default 20)")
    p.add_argument("--window", default="1280x720", help="window size WxH, 640x360 to 7680x4320 (default 1280x720)")
    p.add_argument("--fullscreen", action="store_true")
    p.add_argument("--speed-noise", type=float, default=0.0,
                   help="noise of the simulated speed sensor (m/s, at most 5); > 0 measures the error with the "
                        "Kalman filter")
    p.add_argument("--error-scale", action="append", default=[], metavar="CONDITION=FACTOR",
                   help="for testing analyses (a planted effect): with --synthetic keyboard or pedal, the "
                        "participant's errors are FACTOR times larger, in (0, 10], in the blocks of this protocol "
                        "condition, the practice block too if it has it (repeatable, one per condition)")
    add_questionnaire_arguments(p)
    p.add_argument("--out", type=path_argument, required=True, help="root folder of the recordings")


def shown_mpg(value) -> str:
    """A block's mpg under a fuel model as the session's table prints it."""
    if isinstance(value, (int, float)) and math.isfinite(value):
        return f"{value:.2f}"
    return "n/a" if value == NOT_AVAILABLE else "-"


def run(args) -> int:
    participant_number(args.participant)  # a BIDS label with a number, or exit 2
    session_label(args.session)
    if args.headless and not args.synthetic:
        raise InputError(f"--headless: needs --synthetic {SYNTHETIC_FORM} (nobody is at the pedals)")
    check_driver_choices(args)
    if not 0 <= args.speed_noise <= MAX_SPEED_NOISE_MPS:
        raise InputError(f"--speed-noise: expected a number in [0, {MAX_SPEED_NOISE_MPS:g}] (m/s), "
                         f"got {args.speed_noise}")
    if not MIN_SCREENSHOT_EVERY_S <= args.screenshot_every <= MAX_BLOCK_S:
        raise InputError(f"--screenshot-every: expected a number of seconds in [{MIN_SCREENSHOT_EVERY_S:g}, "
                         f"{MAX_BLOCK_S:g}], got {args.screenshot_every}")
    if not 0 <= args.device <= MAX_DEVICE:
        raise InputError(f"--device: expected a joystick index from 0 to {MAX_DEVICE}, got {args.device}")
    width, height = window_size(args.window)
    if not args.headless and not os.environ.get("DISPLAY") and os.environ.get("SDL_VIDEODRIVER") != "dummy":
        raise InputError("no display: run with --headless --synthetic ..., or under a display (or Xvfb)")
    protocol = load_protocol(args.protocol)
    check_duration(protocol, args.duration)
    scales = error_scales(args.error_scale, args.synthetic, protocol)
    asking, script = questionnaire_choice(args, protocol)
    if args.input_kind == "joystick" and not args.synthetic:
        calibrated_joystick(args.device, args.calibration)
    check_recordings_root(args.out)
    places = {"--out": args.out, **({"--screenshot": args.screenshot} if args.screenshot is not None else {})}
    for flag, place in places.items():  # every place checked before any is created
        output_folder(place, flag, create=False)
    out = output_folder(args.out, "--out")
    if args.screenshot is not None:
        output_folder(args.screenshot, "--screenshot")
    if args.advice is not None:
        protocol = replace(protocol, advice=args.advice)
    deadline = not args.headless or args.realtime  # frames paced by the wall clock: a person may be watching
    live = LiveSettings.for_protocol(protocol, realtime=deadline, speed_noise_mps=args.speed_noise,
                                     screenshot_dir=args.screenshot, screenshot_every_s=args.screenshot_every,
                                     render=deadline or args.screenshot is not None, warm_up=deadline,
                                     planner_process=deadline)
    result = run_session(SessionOptions(
        participant=args.participant, session=args.session, out=out, protocol=protocol,
        protocol_source=args.protocol or "default", headless=args.headless, synthetic=args.synthetic,
        input_kind=args.input_kind, device=args.device, calibration_file=args.calibration,
        duration_s=args.duration, live=live, window=(width, height), fullscreen=args.fullscreen,
        keyboard_mode=args.keyboard_mode, error_scale=scales, keyboard_reading=args.keyboard_reading,
        questionnaires=asking, answer_script=script))
    print(f"participant {args.participant}, session {args.session}, counterbalancing group {result.group}: "
          f"{result.folder}")
    print(f"{'run':>4} {'block':<14} {'condition':<13} {'status':<9} {'mpg':>7} {'hbefa4':>7} {'phemlt5':>7} "
          f"{'distance_m':>11} {'time_s':>7} {'rms_err':>8} {'late':>5} {'dropped':>8} {'p99_ms':>7} {'capped':>7}")
    for b in result.blocks:
        mpg = f"{b.mpg:.2f}" if math.isfinite(b.mpg) else "-"
        others = [shown_mpg(b.fuel_models.get(f"mpg_{m}")) for m in ("hbefa4", "phemlight5")]
        rms = f"{b.rms_error_mps2:.3f}" if math.isfinite(b.rms_error_mps2) else "-"
        print(f"{b.run:>4} {b.name:<14} {b.condition:<13} {b.status:<9} {mpg:>7} {others[0]:>7} {others[1]:>7} "
              f"{b.distance_m:>11.0f} {b.travel_time_s:>7.1f} {rms:>8} {b.late_solves:>5} {b.dropped_frames:>8} "
              f"{b.frame_ms_p99:>7.1f} {b.cap_bindings:>7}")
    print("mpg is Eq. 2's; hbefa4 and phemlt5 are SUMO's HBEFA4 and PHEMlight5 over the same frames "
          "(n/a: SUMO not installed).")
    for run, instrument, scores in result.scores:
        print(f"run {run} {instrument}: " + ", ".join(f"{name} {value:.2f}" for name, value in scores.items()))
    if result.profile_path is not None:
        print(f"fitted profile: {result.profile_path}")
    if result.ended_early is not None:
        print(f"the participant ended the session (Esc) {result.ended_early}"
              + ("; its run is marked aborted" if not result.ended_early.startswith("after") else ""))
    return 0


def add_reading_argument(parser) -> None:
    """``--keyboard-reading``, for ``session`` and ``cohort``."""
    parser.add_argument("--keyboard-reading", default=DEFAULT_KEYBOARD_READING,
                        help="how a --synthetic keyboard participant reads the advice: band (they judge the needle "
                             "against the band themselves) or literal (they do what the cue says) (default "
                             f"{DEFAULT_KEYBOARD_READING})")


def check_driver_choices(args) -> None:
    """``--synthetic``, ``--keyboard-mode``, ``--keyboard-reading``, ``--advice`` and ``--duration``
    as given, or InputError naming the one at fault."""
    if args.synthetic is not None and not (args.synthetic in (*PARTICIPANT_KINDS, "human")
                                           or args.synthetic.startswith("markov:")):
        raise InputError(f"--synthetic {shown(args.synthetic)}: expected {SYNTHETIC_FORM}")
    if args.keyboard_mode not in KEYBOARD_MODES:
        raise InputError(f"--keyboard-mode {shown(args.keyboard_mode)}: expected {' or '.join(KEYBOARD_MODES)}")
    if args.keyboard_reading not in KEYBOARD_READINGS:
        raise InputError(f"--keyboard-reading {shown(args.keyboard_reading)}: expected "
                         f"{' or '.join(KEYBOARD_READINGS)}")
    if args.keyboard_reading != DEFAULT_KEYBOARD_READING and args.synthetic != "keyboard":
        raise InputError(f"--keyboard-reading {args.keyboard_reading}: only for --synthetic keyboard")
    if args.keyboard_reading != DEFAULT_KEYBOARD_READING and args.error_scale:
        raise InputError(f"--error-scale: not with --keyboard-reading {args.keyboard_reading} (the cue, not the "
                         "participant's band, moves their keys)")
    if args.advice is not None and args.advice not in ADVICE_MODES:
        raise InputError(f"--advice {shown(args.advice)}: expected {' or '.join(ADVICE_MODES)}")
    if args.synthetic and args.synthetic.startswith("markov:"):
        try:
            load_profile(args.synthetic.partition(":")[2])
        except ProfileError as exc:
            raise InputError(f"--synthetic {args.synthetic}: {exc}") from None
    if args.duration is not None and not 0 < args.duration <= MAX_BLOCK_S:
        raise InputError(f"--duration: expected a number of seconds in (0, {MAX_BLOCK_S:g}], got {args.duration}")


def add_questionnaire_arguments(parser, person: bool = True) -> None:
    """``--answers`` (and, for ``session``, ``--questionnaires``)."""
    parser.add_argument("--answers", type=path_argument, metavar="FILE",
                        help="a synthetic participant answers the protocol's questionnaires as this TOML file "
                             "scripts (docs/recording.md §8); without it they are skipped")
    if person:
        parser.add_argument("--questionnaires", choices=("ask", "skip"),
                            help="ask the protocol's questionnaires after its blocks (default: ask a person, skip "
                                 "for a synthetic participant unless --answers scripts them)")


def questionnaire_choice(args, protocol) -> tuple[bool, AnswerScript | None]:
    """Whether the session asks ``protocol``'s questionnaires, and the script answering them
    for a synthetic participant: a person is asked unless ``--questionnaires skip``; a
    synthetic participant only with ``--answers``, which must answer every instrument in
    every condition asked. InputError (one line) for a choice that cannot hold."""
    asked = getattr(args, "questionnaires", None)
    if args.answers is not None:
        if not args.synthetic:
            raise InputError("--answers: only with --synthetic (a person answers on the HUD)")
        if asked == "skip":
            raise InputError("--answers: not with --questionnaires skip")
    if not protocol.questionnaires:
        if args.answers is not None or asked == "ask":
            raise InputError(f"{'--answers' if args.answers is not None else '--questionnaires ask'}: protocol "
                             f"{protocol.name} asks no questionnaires (its questionnaires key is empty)")
        return False, None
    if args.answers is None:
        if args.synthetic and asked == "ask":
            raise InputError(f"--questionnaires ask: nobody can answer for --synthetic {args.synthetic}"
                             + (" in a headless session" if getattr(args, "headless", True) else "")
                             + "; give --answers FILE, the scripted answerer")
        return bool(not args.synthetic and asked != "skip"), None
    script = load_answer_script(args.answers)
    for index, block in enumerate((protocol.practice, *protocol.blocks)):
        script.require(block.condition, protocol.asked_after(block, practice=index == 0))
    return True, script


def check_recordings_root(path) -> None:
    """InputError unless ``path`` (``--out``) lies outside every dataset's participant folder
    (:func:`study.recording.bids.enclosing_participant_folder`)."""
    try:
        inside = enclosing_participant_folder(Path(path))
    except (OSError, RuntimeError) as exc:  # a name the system cannot resolve, a loop of links
        raise InputError(f"--out {str(path)[:80]}: cannot resolve the folder ({exc})") from None
    if inside is not None:
        raise InputError(f"--out {path}: inside {inside.name}, a participant's folder of the dataset at "
                         f"{inside.parent}; choose a folder outside every sub-* folder")


def window_size(text: str) -> tuple[int, int]:
    """``WxH`` as (width, height) in pixels, each within the bounds a HUD can be drawn in."""
    match = re.fullmatch(r"([0-9]{1,5})[xX]([0-9]{1,5})", text.strip())
    width, height = (int(match[1]), int(match[2])) if match else (0, 0)
    if not (MIN_WINDOW[0] <= width <= MAX_WINDOW[0] and MIN_WINDOW[1] <= height <= MAX_WINDOW[1]):
        raise InputError(f"--window {text!r}: expected WxH from {MIN_WINDOW[0]}x{MIN_WINDOW[1]} to "
                         f"{MAX_WINDOW[0]}x{MAX_WINDOW[1]} pixels, e.g. 1280x720")
    return width, height
