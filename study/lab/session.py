"""A whole lab session: the protocol's blocks in the participant's order, recorded.

For each block: the instruction screen (while the planner builds its problems), the
block itself, and its end-of-block summary. One learner of the participant
(:class:`drivermodel.personal.PersonalDriverModel`, docs/design.md §11.2-§11.4) runs
through the whole session, starting from the protocol's population profile: it counts
transitions within each block (never across a block's start), identifies the driver's
response, fits the participant's own bins at the end of a completed practice block
(``followable`` advice; the ``legacy`` advice keeps the population's bins and no
response) and gates the personalised SMPC between the population's model and theirs.
At the end the participant's profile, fitted on the bins the learner ended on from this
session's advised experimental blocks, is written beside the runs (in the session's
``beh/`` folder, :func:`study.recording.bids.run_folder`) with the response.
"""

import math
import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pygame

from drivermodel.estimation import DirichletPrior
from drivermodel.fitting import fit_profile
from drivermodel.human import HumanDriver, HumanDriverConfig
from drivermodel.personal import PersonalDriverModel
from drivermodel.personal_bins import carry_chain
from drivermodel.profile import ProfileError, load_profile, save_profile
from drivermodel.synthetic import MarkovDriver
from sim import software_version
from study.errors import InputError, Terminated, shown
from study.instruments import INSTRUMENTS
from study.lab.answering import AnswerScript, KeyControls, PedalControls, ScriptedAnswerer
from study.lab.block_setup import set_up_block
from study.lab.calibration import load_calibrations
from study.lab.hud import Hud
from study.lab.inputs import DEFAULT_KEYBOARD_MODE, JoystickInput, KeyboardInput, SyntheticInput
from study.lab.live import BlockDrive, BlockResult, LiveSettings, summary_lines
from study.lab.participants import DEFAULT_KEYBOARD_READING, MAX_ERROR_SCALE, PARTICIPANT_KINDS, make_participant
from study.lab.planner import InlinePlanner, PlannerProcess
from study.lab.questionnaire import Pace, ask
from study.recording.bids import check_run_folder, profile_stem, session_folder
from study.recording.dataset import record_participant
from study.recording.phenotype import PhenotypeRow, record_phenotype, write_answers
from study.recording.protocol import Protocol, participant_number
from study.recording.recorder import open_next_run

SCALED_PARTICIPANTS = ("keyboard", "pedal")
"""Synthetic participants whose errors ``--error-scale`` can enlarge (docs/design.md §12.5)."""

@dataclass(frozen=True)
class SessionOptions:
    """How to run a session (the command line's choices).

    Attributes
    ----------
    participant : str
        Id with a number (P07), which picks the counterbalancing group.
    session : int
    out : Path
        Root of the BIDS-style folders.
    protocol : Protocol
    protocol_source : str
    headless : bool
        SDL's dummy video and audio drivers; screens continue by themselves.
    synthetic : str or None
        ``keyboard``, ``pedal`` or ``perfect`` (HUD participants,
        :func:`study.lab.participants.make_participant`), ``markov:PROFILE`` or ``human``:
        a synthetic driver at the pedals.
    input_kind : str
        ``keyboard`` or ``joystick`` for a person.
    device : int
        Which joystick.
    calibration_file : Path
    duration_s : float or None
        Overrides every block's duration.
    live : LiveSettings
    window : (int, int)
    fullscreen : bool
    keyboard_mode : str
        ``ramp`` or ``lever``: the keyboard's pedals, a person's or a synthetic keyboard participant's.
    keyboard_reading : str
        How a synthetic keyboard participant reads the advice
        (:data:`study.lab.participants.KEYBOARD_READINGS`).
    questionnaires : bool
        Ask the protocol's questionnaires after its blocks (``Protocol.asked_after``).
    answer_script : AnswerScript or None
        Who answers them for a synthetic participant (None: the person at the device).
    error_scale : tuple of (str, float)
        A planted effect for testing an analysis (docs/design.md §12.5): (condition,
        factor) pairs; a synthetic HUD participant's errors are multiplied by factor in
        that condition's blocks (1 in the others).
    """

    participant: str
    session: int
    out: Path
    protocol: Protocol
    protocol_source: str
    headless: bool
    synthetic: str | None
    input_kind: str
    device: int
    calibration_file: Path
    duration_s: float | None
    live: LiveSettings
    window: tuple[int, int] = (1280, 720)
    fullscreen: bool = False
    keyboard_mode: str = DEFAULT_KEYBOARD_MODE
    error_scale: tuple[tuple[str, float], ...] = ()
    keyboard_reading: str = DEFAULT_KEYBOARD_READING
    questionnaires: bool = False
    answer_script: AnswerScript | None = None


@dataclass(frozen=True)
class SessionResult:
    """What a session produced.

    Attributes
    ----------
    group : int
        The counterbalancing group.
    blocks : tuple of BlockResult
        The blocks driven, in order (a block the participant ended is marked aborted).
    profile_path : Path or None
        The participant's fitted profile, if any experimental block gave advice.
    folder : Path
        The folder of the session's runs and profile, ``sub-<id>/ses-<n>/beh``.
    ended_early : str or None
        How the participant ended the session before its last block (Esc), if they did.
    scores : tuple of (int, str, dict)
        Each questionnaire answered: the run it followed, the instrument and its scores.
    """

    group: int
    blocks: tuple[BlockResult, ...]
    profile_path: Path | None
    folder: Path
    ended_early: str | None = None
    scores: tuple[tuple[int, str, dict], ...] = ()


def run_session(options: SessionOptions) -> SessionResult:
    """Run every block of the protocol for this participant and record it.

    A participant who presses Esc ends the session normally: the block is recorded as
    ``aborted`` and the profile is fitted from what was driven. Anything else that ends
    it (Ctrl-C, SIGTERM, a failure) marks the open run ``aborted``, ends the planner
    process and propagates.

    Before the first run is opened the participant is listed in the root's BIDS dataset
    files (:func:`study.recording.dataset.record_participant`), so that a session that ends
    early is listed too. Each run's sidecar records its ``position`` in the session (0
    for the practice block, then 1, 2, ... in the order driven) and whether it is the
    ``practice``.
    """
    if options.headless:
        os.environ["SDL_VIDEODRIVER"] = "dummy"
        os.environ["SDL_AUDIODRIVER"] = "dummy"
    protocol = options.protocol
    number = participant_number(options.participant)
    group, ordered = protocol.order_for(number)
    blocks = [protocol.practice, *ordered]
    if options.duration_s is not None:
        blocks = [replace(b, duration_s=options.duration_s) for b in blocks]
    population = _profile(protocol.population_profile)
    # every file the session needs is read here, before it starts: none inside it (study.lab.block_setup)
    setups = [set_up_block(block, protocol.population_profile, options.live.plan_settings) for block in blocks]
    learner = PersonalDriverModel(population.bins, population.chain.transition, protocol.prior_strength,
                                  setups[0].scenario.world.step_s,
                                  personal=options.live.advice != "legacy",
                                  population_name=population.driver_id)
    folder = check_run_folder(options.out, options.participant, options.session)
    session_dir = session_folder(options.out, options.participant, options.session)
    record_participant(options.out, options.participant, group, software_version())
    hud = Hud(options.window, options.fullscreen, protocol.view)
    planner = PlannerProcess() if options.live.planner_process else InlinePlanner()
    stop = {"now": False}
    results, fitted, ended_early, open_run, drive, scores = [], [], None, None, None, []
    try:
        for index, (block, setup) in enumerate(zip(blocks, setups)):
            source = make_source(options, block, setup.scenario, number)
            learner.end_run()  # transitions are counted within a block, never across its start
            drive = None
            # after every run of the session (older layout's included), and after a session recording beside it
            recorder = open_run = open_next_run(folder, session_dir, options.participant, options.session, {
                "block": block.name, "condition": block.condition, "position": index, "practice": index == 0,
                "group": group, "participant_number": number,
                "protocol": protocol.name, "protocol_source": options.protocol_source, "scenario": block.scenario,
                "seed": block.seed, "duration_s": block.duration_s,
                **({"end_at_m": block.end_at_m} if block.end_at_m else {}), "software_version": software_version(),
                "input": source.describe(), "keyboard_mode": _keyboard_mode(options), "realtime": options.live.realtime,
                "frame_rate": options.live.frame_rate, "population_profile": population.driver_id,
                "advice": options.live.advice,
                "preview_s": options.live.preview_s if options.live.advice != "legacy" else None,
                "profile_before": _profile_state(learner),
                **({"error_scale": _error_scale(options, block)} if options.error_scale else {})})
            drive = BlockDrive(block, setup, source, hud, recorder, learner, options.live,
                               protocol.lead_vehicle_gap_m, practice=index == 0)
            _show(hud, options, block.name, [block.instructions or "Follow the advice.", "Preparing the advice..."],
                  "", f"{block.name}_instructions")
            drive.prepare(planner)
            if not _wait(hud, options, block.name, [block.instructions or "Follow the advice."],
                         "Press SPACE to start", f"{block.name}_ready"):
                recorder.event(0.0, "quit", "the participant ended the session (Esc) before the block")
                recorder.close("aborted", ended_by="participant")
                open_run, ended_early = None, f"before block {block.name}"
                break
            result = drive.run(lambda: stop["now"])
            if index == 0 and result.status == "complete":
                learner.end_practice()  # the participant's bins, from a whole practice block only
            recorder.close(result.status, **_sidecar_result(result, learner),
                           **({} if result.status == "complete" else {"ended_by": "participant"}))
            open_run = None
            results.append(result)
            if index > 0 and result.bins.size >= 2:  # an experimental block that gave advice
                fitted.append((result.bins, str(recorder.step_log)))
            if result.status != "complete":
                ended_early = f"in block {block.name}"
                break
            asked = protocol.asked_after(block, practice=index == 0) if options.questionnaires else ()
            if asked and not _answer(hud, options, block, index, recorder, source, number, asked, scores):
                ended_early = f"after block {block.name}, in its questionnaire"
                break
            if not _wait(hud, options, f"End of {block.name}", summary_lines(result), "Press SPACE to continue",
                         f"{block.name}_summary"):
                if index < len(blocks) - 1:
                    ended_early = f"after block {block.name}"
                break
    except BaseException as exc:
        if open_run is not None:
            reason = _ending(exc)
            try:
                open_run.event(getattr(drive, "t", 0.0), "quit", f"the session was ended: {reason}")
                open_run.close("aborted", ended_by=reason)
            except (OSError, ValueError):  # it cannot be closed (driverloop recover will); ``exc`` goes on
                pass
        raise
    finally:
        planner.close()
        pygame.quit()
    profile_path = _write_profile(folder, options, population, protocol.prior_strength, fitted, learner)
    return SessionResult(group, tuple(results), profile_path, folder, ended_early, tuple(scores))


def _answer(hud, options: SessionOptions, block, position: int, recorder, source, number: int, asked,
            scores: list) -> bool:
    """Ask ``asked`` (instrument ids) after ``block``'s run and record the answers: the run's
    ``_answers.tsv`` whole, then its rows of the dataset's phenotype tables
    (:mod:`study.recording.phenotype`). A script answers with draws seeded by the participant,
    the block's seed and its ``position`` in the session. False if the participant pressed
    Esc: nothing of the questionnaire is recorded."""
    if options.answer_script is not None:
        rng = np.random.default_rng([number, block.seed, position, 11])
        controls = ScriptedAnswerer(options.answer_script, block.condition, rng)
    else:
        controls = PedalControls(source) if options.input_kind == "joystick" else KeyControls()
    shots = options.live.screenshot_dir
    answers = ask(hud, asked, controls, Pace(not options.headless or options.live.realtime, options.live.frame_rate),
                  render=options.live.render or shots is not None,
                  screenshot=None if shots is None else shots / f"{block.name}_questionnaire")
    if answers is None:
        return False
    values = {i: tuple(a.value for a in answers if a.instrument == i) for i in asked}
    write_answers(recorder.folder, recorder.name, answers)
    record_phenotype(options.out, [PhenotypeRow(recorder.name, block.name, block.condition, values)])
    scores += [(recorder.name.run, i, INSTRUMENTS[i].score(v)) for i, v in values.items()]
    return True


def _ending(exc: BaseException) -> str:
    """What ended a session that did not end normally, for its open run's sidecar."""
    if isinstance(exc, KeyboardInterrupt):
        return "SIGINT"
    if isinstance(exc, Terminated):
        return str(exc)
    return f"error: {type(exc).__name__}"


def make_source(options: SessionOptions, block, scenario, number: int):
    """The input source of this block (a fresh synthetic driver per block, seeded by block)."""
    vehicle = scenario.world.vehicle
    if options.synthetic in PARTICIPANT_KINDS:
        return make_participant(options.synthetic, number, options.keyboard_mode, vehicle, seed=block.seed,
                                error_scale=_error_scale(options, block), reading=options.keyboard_reading)
    if options.synthetic:
        kind, _, name = options.synthetic.partition(":")
        rng = np.random.default_rng([number, block.seed, 5])
        if kind == "human":
            return SyntheticInput(HumanDriver(HumanDriverConfig(), 1.0 / options.live.frame_rate, rng), vehicle,
                                  per_frame=True, label="human")
        profile = _profile(name)
        steps = int(math.ceil(block.duration_s / scenario.world.step_s)) + 20
        return SyntheticInput(MarkovDriver(profile.chain, profile.bins, steps, rng), vehicle, per_frame=False,
                              label=f"markov:{profile.driver_id}")
    if options.input_kind == "joystick":
        return _joystick(options)
    keyboard = KeyboardInput(mode=options.keyboard_mode)
    keyboard.start()
    return keyboard


def _error_scale(options: SessionOptions, block) -> float:
    """The planted factor of this block's condition (1: none planted)."""
    return dict(options.error_scale).get(block.condition, 1.0)


def _keyboard_mode(options: SessionOptions) -> str | None:
    """The keyboard mode, if a keyboard is at the pedals (a person's or a synthetic participant's)."""
    at_keys = options.synthetic == "keyboard" or (options.synthetic is None and options.input_kind == "keyboard")
    return options.keyboard_mode if at_keys else None


def _joystick(options: SessionOptions):
    return JoystickInput(*calibrated_joystick(options.device, options.calibration_file))


def calibrated_joystick(device: int, calibration_file: Path):
    """The joystick ``device`` and its calibration from ``calibration_file``.

    The session command calls it before it creates any folder, so that a missing device
    or a bad calibration file is refused with nothing written.

    Returns
    -------
    (pygame.joystick.Joystick, DeviceCalibration)

    Raises
    ------
    InputError
        The calibration file cannot be read, no joystick ``device`` is connected, or the
        file holds no calibration for it.
    """
    try:
        calibrations = load_calibrations(calibration_file)
    except ValueError as exc:
        raise InputError(f"--calibration {exc}") from None
    pygame.joystick.init()
    if pygame.joystick.get_count() <= device:
        raise InputError(f"--device {device}: {pygame.joystick.get_count()} joystick(s) connected")
    joystick = pygame.joystick.Joystick(device)
    if joystick.get_guid() not in calibrations:
        raise InputError(f"--calibration {calibration_file}: no calibration for {joystick.get_name()} "
                         f"(GUID {joystick.get_guid()}); run driverloop calibrate first")
    return joystick, calibrations[joystick.get_guid()]


def _profile(name: str):
    try:
        return load_profile(name)
    except ProfileError as exc:
        raise InputError(str(exc)) from None


def _show(hud, options: SessionOptions, title: str, lines, footer: str, shot: str) -> None:
    hud.screen_with_text(title, lines, footer)
    hud.present()
    if options.live.screenshot_dir is not None:
        options.live.screenshot_dir.mkdir(parents=True, exist_ok=True)
        pygame.image.save(hud.screen, str(options.live.screenshot_dir / f"{shot}.png"))


def _wait(hud, options: SessionOptions, title: str, lines, footer: str, shot: str) -> bool:
    """Show a screen until SPACE (True) or Esc (False); headless sessions continue at once."""
    _show(hud, options, title, lines, footer, shot)
    if options.headless:
        return True
    clock = pygame.time.Clock()
    while True:
        for event in pygame.event.get():
            if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE):
                return False
            if event.type == pygame.KEYDOWN and event.key == pygame.K_SPACE:
                return True
        clock.tick(30)


def _profile_state(learner: PersonalDriverModel) -> dict:
    """The learner's Q-hat and its counts, and the bins they are on (the residual's; the error's in legacy)."""
    return {"Q": learner.transition.tolist(), "counts": learner.counts.tolist(),
            "bins_mps2": learner.bins.values_mps2.tolist(), "bins_source": learner.bins_source}


def _sidecar_result(result: BlockResult, learner: PersonalDriverModel) -> dict:
    finite = lambda x: None if not math.isfinite(x) else x
    return {"distance_m": result.distance_m, "travel_time_s": result.travel_time_s, "fuel_ml": result.fuel_ml,
            "mpg": finite(result.mpg), **result.fuel_models, "fuel_classes": result.fuel_classes,
            "rms_error_mps2": finite(result.rms_error_mps2), "late_solves": result.late_solves,
            "dropped_frames": result.dropped_frames, "frame_ms_p50": result.frame_ms_p50,
            "frame_ms_p99": result.frame_ms_p99, "red_violations": result.red_violations,
            "collisions": result.collisions, "cap_bindings": result.cap_bindings, **result.learning, "profile_after": _profile_state(learner)}


def _write_profile(folder: Path, options: SessionOptions, population, strength: float,
                   fitted: list[tuple[np.ndarray, str]], learner: PersonalDriverModel) -> Path | None:
    """The participant's profile fitted from this session's advised experimental blocks
    (``fitted``: each block's bins in the learner's bins and its ``_beh.tsv``), which it
    lists as its sources, in the run folder ``folder``; never overwritten, nor named like
    a profile of the session recorded before the ``beh/`` folder (in its parent). The
    practice block and runs of earlier sessions are left out.

    It is fitted on the bins the learner ended on (the participant's, after a completed
    practice with followable advice), with the population's chain carried onto them as
    the prior (:func:`drivermodel.personal_bins.carry_chain`), and it records the
    identified response, where the bins came from and the advice mode in its extra
    fields (kept by :func:`drivermodel.profile.save_profile` and ``load_profile``).
    """
    if not fitted:
        return None
    bins = learner.bins
    carried = carry_chain(population.chain.transition, population.bins, bins)
    own = bins.size != population.bins.size or not np.allclose(bins.values_mps2, population.bins.values_mps2)
    prior = DirichletPrior.from_matrix(carried, strength, f"profile:{population.driver_id}"
                                       + (" carried onto the participant's bins" if own else ""))
    profile = fit_profile([b for b, _ in fitted], bins, prior, options.participant, [source for _, source in fitted])
    profile = replace(profile, extra={**profile.extra, "response_model": learner.response_model.to_json(),
                                      "bins_source": learner.bins_source, "advice": options.live.advice})
    base = folder / profile_stem(options.participant, options.session)
    path, k = Path(f"{base}.json"), 2
    while True:  # the name reserved by creating it exclusively: a session beside this one takes another
        if not (folder.parent / path.name).exists():
            try:
                open(path, "x").close()
                break
            except FileExistsError:
                pass
        path, k = Path(f"{base}-{k}.json"), k + 1
    try:
        return save_profile(profile, path)
    except BaseException:  # no empty reservation left behind
        path.unlink(missing_ok=True)
        raise


def error_scales(values: list[str], synthetic: str | None, protocol) -> tuple[tuple[str, float], ...]:
    """``--error-scale CONDITION=FACTOR`` values as ``(condition, factor)`` pairs, checked.

    Only a synthetic keyboard or pedal participant's errors can be scaled; each condition
    is one of the protocol's blocks' (its practice's included), given once, with a factor
    in (0, :data:`study.lab.participants.MAX_ERROR_SCALE`] (docs/design.md §12.5).

    Raises
    ------
    InputError
        One line naming the value at fault.
    """
    if not values:
        return ()
    if synthetic not in SCALED_PARTICIPANTS:
        raise InputError(f"--error-scale: only with --synthetic {' or '.join(SCALED_PARTICIPANTS)} (it plants an "
                         f"effect in a synthetic participant's errors), got "
                         + ("no --synthetic" if synthetic is None else f"--synthetic {shown(synthetic)}"))
    conditions = tuple(dict.fromkeys(b.condition for b in (protocol.practice, *protocol.blocks)))
    scales = {}
    for value in values:
        condition, equals, text = value.partition("=")
        condition = condition.strip()
        if not equals:
            raise InputError(f"--error-scale {shown(value)}: expected CONDITION=FACTOR, e.g. personalised=3")
        try:
            factor = float(text)
        except ValueError:
            factor = math.nan
        if condition not in conditions:
            raise InputError(f"--error-scale {shown(value)}: expected CONDITION=FACTOR with a condition of protocol "
                             f"{protocol.name} ({', '.join(conditions)})")
        if not 0 < factor <= MAX_ERROR_SCALE:
            raise InputError(f"--error-scale {shown(value)}: expected a factor in (0, {MAX_ERROR_SCALE:g}] after "
                             f"'{condition}='")
        if condition in scales:
            raise InputError(f"--error-scale: condition {condition} given twice")
        scales[condition] = factor
    return tuple(scales.items())
