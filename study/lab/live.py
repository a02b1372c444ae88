"""The live loop of a lab session: human -> simulation -> learner -> SMPC -> advice.

Physics runs at the frame rate (60 Hz) with the participant's applied control; the
control step is 0.5 s (30 frames). At the start of step k the session

1. closes step k - 1: the mean applied control over the step (from a Kalman estimate
   when speed is noisy) and the advice u(k - 1) go to the session's learner
   (:mod:`study.lab.learning`), which measures the error and the residual against the
   driver's identified response and reads it into its bins;
2. takes the advice u(k) the planner computed during step k - 1, or, if it is late,
   the next control of the shifted previous plan (a late solve, logged), and shows it
   (:mod:`study.lab.advice_shown`: the followable preview and band, or the legacy marker);
3. asks the planner for step k + 1, from the state predicted at its start and, when
   personalising, the learner's model.

Every frame the input source is given the :class:`~study.lab.display.Display` drawn on
the previous frame: all a HUD participant perceives (docs/design.md §11.1).

Headless runs go as fast as they can and wait for every plan (so they are deterministic
and never late), or pace themselves in real time with ``realtime``.
"""

import math
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pygame

from assist.target import TargetSpeedConfig, target_speed
from drivermodel.excitation import Multisine
from drivermodel.kalman import AccelerationFilter, applied_control as kalman_applied_control
from sim.backend import SCALAR
from sim.fuel import fuel_rate_mlps, miles_per_gallon
from sim.fuel_models import FuelScores, ScoringConfig, score_frames
from sim.lights import Road
from sim.messages import Advice, Observation
from sim.metrics import count_collisions
from sim.vehicle import clip_control, step as vehicle_step
from study.lab.advice_shown import AdviceShown
from study.lab.block_setup import BlockSetup
from study.lab.fuel_count import CountSetting, count_fuel
from study.lab.hud import Hud, HudState
from study.lab.identification import TrackingLog
from study.lab.inputs import FrameInput, InputSource, applied_control
from study.lab.lead import LeadCar
from study.lab.learning import BlockLearning
from study.lab.planner import InlinePlanner, PlannerProcess, PlanningSetup
from study.recording.protocol import Block
from study.recording.recorder import RunRecorder


@dataclass(frozen=True)
class LiveSettings:
    """How a block runs.

    Attributes
    ----------
    realtime : bool
        Pace frames by the wall clock (the lab); otherwise run as fast as possible.
    frame_rate : int
    speed_noise_mps : float
        Noise of the simulated speed sensor; above 0 the applied control is measured by
        the Kalman filter instead of read from the pedals.
    screenshot_dir : Path or None
    screenshot_every_s : float
        Simulated time between screenshots.
    population_profile : str
        The SMPC's starting model.
    planner_settings : tuple of str
    noise_seed : int
    advice : str
        ``followable``, ``planned`` or ``legacy`` (:mod:`study.lab.advice_shown`); ``planned``
        plans the drawn markers (:attr:`plan_settings`).
    preview_s : float
        The followable marker's look-ahead.
    render : bool
        Draw every frame's pixels. A synthetic participant perceives the frame's
        :class:`~study.lab.display.Display`, not its pixels, so a headless session that
        is neither paced in real time nor screenshotted leaves them undrawn: the same
        recordings, faster (docs/design.md §11.1).
    warm_up : bool
        Build the planner's problems before each block, for the real-time deadline
        (:meth:`study.lab.planner.PlannerProcess.configure`); a session that waits for
        every solve (not ``realtime``) gives the same advice without.
    excitation_mps : float
        Peak of the known multisine on the planned advice's marker (0: none;
        docs/design.md §11.8) ...
    excitation_in_blocks : bool
        ... in the practice only, or in every block.
    look_past_s : float
        The planner's observations carry the SPaT of the light after the next once the car
        will have crossed the next one's green within this long (``Road.light_to_plan_for``;
        0: always the next light's). The HUD shows the next light, always.
    marker_share : float
        The followable marker is drawn this share of the way from the needle to the plan's
        speed ahead (``study.lab.advice_shown.AdviceShown``; 1: the plan's speed).
    plan_trace_s : float
        The HUD draws the plan's speeds over the next this long (0: no trace;
        :meth:`study.lab.advice_shown.AdviceShown.trace_at`).
    fuel_count_s : float
        Before a personalised block, how much of it the participant, as their own tracking
        of the marker predicts them, drives under each model, for the gate's fuel count
        (docs/design.md §11.9; at most the block; 0: the held-out count alone decides).
    lead_driving : str
        How the simulated car ahead drives (``Protocol.lead_vehicle_driving``).
    planner_process : bool
        Solve in a planner process of its own, so that no solve stalls a frame (a person's
        session, or one paced in real time); otherwise in the session's process
        (:class:`study.lab.planner.InlinePlanner`), the same advice without the process's
        start-up and round trips (docs/design.md §13.1).
    """

    realtime: bool = True
    frame_rate: int = 60
    speed_noise_mps: float = 0.0
    screenshot_dir: Path | None = None
    screenshot_every_s: float = 20.0
    population_profile: str = "paper-scenario-1"
    planner_settings: tuple[str, ...] = ()
    noise_seed: int = 0
    advice: str = "followable"
    preview_s: float = 2.0
    render: bool = True
    warm_up: bool = True
    planner_process: bool = True
    excitation_mps: float = 0.0
    excitation_in_blocks: bool = False
    fuel_count_s: float = 0.0
    look_past_s: float = 0.0
    marker_share: float = 1.0
    plan_trace_s: float = 0.0
    lead_driving: str = "glosa"

    @classmethod
    def for_protocol(cls, protocol, **choices) -> "LiveSettings":
        """The settings of a session of ``protocol``: its population profile, planner settings,
        advice and preview, with ``choices`` (the other fields) given."""
        return cls(population_profile=protocol.population_profile, planner_settings=protocol.planner_settings,
                   advice=protocol.advice, preview_s=protocol.preview_s, excitation_mps=protocol.excitation_mps,
                   excitation_in_blocks=protocol.excitation_in_blocks, fuel_count_s=protocol.fuel_count_s,
                   look_past_s=protocol.look_past_s, marker_share=protocol.marker_share,
                   plan_trace_s=protocol.plan_trace_s, lead_driving=protocol.lead_vehicle_driving, **choices)

    @property
    def plan_settings(self) -> tuple[str, ...]:
        """The planner's settings: the protocol's, and for the planned advice the marker
        formulation for a participant who closes the gap to the marker over the preview
        (docs/design.md §11.7)."""
        if self.advice != "planned":
            return self.planner_settings
        return (*self.planner_settings, f"controller.mpc.marker_tracking_s={self.preview_s}")

    @classmethod
    def unpaced(cls, protocol, **choices) -> "LiveSettings":
        """A headless synthetic session's fast path (docs/design.md §13.1): not paced in real
        time, no pixels, the planner in this process and its problems built as needed."""
        return cls.for_protocol(protocol, realtime=False, render=False, warm_up=False, planner_process=False,
                                **choices)


@dataclass(frozen=True)
class BlockResult:
    """What a block produced, for the summary screen and the session's report.

    ``bins`` are the bins of its steps in the learner's bins; ``learning`` its sidecar
    fields (:meth:`study.lab.learning.BlockLearning.sidecar`). ``travel_time_s`` is the
    time driven; ``fuel_models`` holds ``fuel_ml_<model>`` and ``mpg_<model>`` of the
    frames driven under every fuel model (docs/design.md §3.10), ``fuel_classes`` each
    model's vehicle class.
    """

    name: str
    condition: str
    run: int
    status: str
    distance_m: float
    fuel_ml: float
    mpg: float
    rms_error_mps2: float
    late_solves: int
    dropped_frames: int
    frame_ms_p50: float
    frame_ms_p99: float
    red_violations: int
    collisions: int
    bins: np.ndarray
    cap_bindings: int = 0
    learning: dict = field(default_factory=dict)
    travel_time_s: float = 0.0
    fuel_models: dict = field(default_factory=dict)
    fuel_classes: dict = field(default_factory=dict)


class BlockDrive:
    """One block driven live. Build it, then :meth:`run` it.

    Parameters
    ----------
    block : Block
    setup : BlockSetup
        The block's road, lights and vehicle, its target and its planner, read at the session's start.
    source : InputSource
    hud : Hud
    recorder : RunRecorder
    learner : PersonalDriverModel
        The participant's online model, carried across blocks; it measures the errors
        (in its bins) and gives the personalised SMPC its model.
    settings : LiveSettings
    lead_gap_m : float
        A simulated car ahead (0: none).
    practice : bool
        The session's practice block: the planned advice's marker carries the protocol's
        excitation (in every block with ``excitation_in_blocks``), and a block that does
        not plan through the participant's model identifies their tracking from it
        (:mod:`study.lab.identification`). The followable advice's practice identifies it
        too, without an excitation, for the gate's fuel count (docs/design.md §11.9).
    """

    def __init__(self, block: Block, setup: BlockSetup, source: InputSource, hud: Hud, recorder: RunRecorder, learner,
                 settings: LiveSettings, lead_gap_m: float, practice: bool = False):
        self.block, self.setup, self.source, self.hud, self.recorder = block, setup, source, hud, recorder
        self.scenario = scenario = setup.scenario
        self.settings, self.lead_gap_m = settings, lead_gap_m
        self.learning = BlockLearning(learner, recorder, block.condition == "personalised")
        world = scenario.world
        self.vp, self.fp, self.step_s = world.vehicle, world.fuel, world.step_s
        self.frame_s = 1.0 / settings.frame_rate
        self.frames_per_step = int(round(self.step_s / self.frame_s))
        self.road = Road(world.road, block.seed, world.fleet.initial_positions_m[0] + 40.0 * block.duration_s + 2e3)
        # the target the plan works towards, recorded with each step: the planner's settings' (§3.4)
        self.target_config: TargetSpeedConfig = setup.target
        self.s, self.v = world.fleet.initial_positions_m[0], world.fleet.initial_speed_mps
        self.lead = LeadCar(scenario, self.s, self.v, lead_gap_m, settings.lead_driving) if lead_gap_m > 0 else None
        self.advising = block.condition != "none"
        self.planner = None
        self.kalman = AccelerationFilter(self.frame_s, max(settings.speed_noise_mps, 1e-3), initial_speed_mps=self.v) \
            if settings.speed_noise_mps > 0 else None
        self.noise = np.random.default_rng([settings.noise_seed, block.seed, 6])
        excited = settings.advice == "planned" and settings.excitation_mps > 0 and self.advising and \
            (practice or settings.excitation_in_blocks)
        excitation = Multisine(settings.excitation_mps, seed=block.seed) if excited else None
        self.shown = AdviceShown(settings.advice, settings.preview_s, self.vp, self.step_s, excitation,
                                 settings.marker_share)
        logged = excited or (practice and self.advising and settings.advice == "followable")
        self.tracking = TrackingLog(excitation, self.frame_s, self.vp) if logged else None

    # -- planner -----------------------------------------------------------------------
    def prepare(self, planner: PlannerProcess | InlinePlanner) -> None:
        """Configure the session's planner for this block (during the instruction screen)."""
        if not self.advising:
            return
        self.planner = planner
        personalising = self.learning.personalised and self.learning.learner.personal
        planning = self.setup.planning_with(driver_response=personalising)
        if personalising and self.settings.fuel_count_s > 0:
            self._count_fuel(planning)
        model, response, _ = self.learning.request()
        planner.configure(planning, self._observation(0, 0.0, self.s, self.v, None, response), model=model,
                          warm=self.settings.warm_up)

    def _count_fuel(self, planning: PlanningSetup) -> None:
        """The gate's fuel count for this block (:mod:`study.lab.fuel_count`), told to the learner and recorded."""
        learner = self.learning.learner
        setting = CountSetting(planning, self.scenario, self.lead_gap_m, self.settings.advice, self.settings.preview_s,
                               min(self.settings.fuel_count_s, self.block.duration_s), self.settings.look_past_s,
                               self.settings.marker_share, self.settings.lead_driving)
        count = count_fuel(setting, learner.personal_model(), learner.planned_response, learner.tracking_model)
        learner.record_fuel_count(count.passed)
        self.learning.fuel_count = count.to_json()
        self.recorder.event(0.0, "fuel_count", f"lost: {count.reason}" if count.reason else
                            f"{'won' if count.passed else 'lost'}: personal {np.mean(count.personal_mpg):.2f} mpg "
                            f"against population {np.mean(count.population_mpg):.2f} predicted over "
                            f"{count.duration_s:g} s")

    def _observation(self, step: int, t: float, s: float, v: float, last_error: float | None,
                     response=None) -> Observation:
        light = self.road.light_to_plan_for(s, v, t, self.settings.look_past_s)
        lead = None if self.lead is None else self.lead.message(t)
        return Observation(vehicle=1, step=step, time_s=t, step_s=self.step_s, position_m=s, speed_mps=v,
                           spat=light.spat(t) if light is not None else None, predecessor=lead,
                           last_error_mps2=last_error, response=response)

    # -- the loop ----------------------------------------------------------------------
    def run(self, should_stop) -> BlockResult:
        """Drive the block; ``should_stop()`` is polled for a quit request."""
        rec, block = self.recorder, self.block
        clock = pygame.time.Clock()
        self.t, self.frame, self.step, self.step_frames = 0.0, 0, 0, 0
        self.start_s, self.fuel_ml, self.step_fuel, self.step_applied = self.s, 0.0, 0.0, 0.0
        self.plan_controls, self.plan_index, self.advice, self.step_state = np.zeros(1), 0, None, None
        self.errors, self.gaps, self.display, self.delay_steps = [], [], None, 0
        self.late = self.dropped = self.violations = self.cap_bindings = 0
        self.paused, self.help_on, self.notifications, self.uf, self.pedals = None, False, [], 0.0, None
        self.driven = ([], [])  # speed and applied control of every frame driven, for the fuel models
        frame_ms, next_shot, status = [], 0.0, "complete"
        rec.event(0.0, "block_start", f"{block.name} ({block.condition})")
        if self.advising:
            self._request(0, 0.0, None, plan_from_now=True)
            self._take_plan(self.planner.wait())
        previous_frame = time.perf_counter()
        while True:
            if self._handle_events(pygame.event.get()) == "quit" or should_stop():
                status = "aborted"
                rec.event(self.t, "quit", "the session was ended")
                break
            if self.step_frames == 0 and not self.paused:
                if self.step_state is not None and self._close_step():
                    break
                self._begin_step()
            self._advance_frame()
            self._draw()
            if self.settings.screenshot_dir is not None and self.t >= next_shot:
                self._screenshot(f"{block.name}_{int(self.t):04d}s")
                next_shot += self.settings.screenshot_every_s
            if self.settings.realtime:
                clock.tick(self.settings.frame_rate)
            now = time.perf_counter()
            interval_ms, previous_frame = (now - previous_frame) * 1e3, now
            frame_ms.append(interval_ms)
            if self.settings.realtime and interval_ms > 1.5e3 / self.settings.frame_rate:
                self.dropped += 1
            rec.frame({"onset_s": self.t, "frame": self.frame,
                       "throttle": self.pedals.throttle if self.pedals else None,
                       "brake": self.pedals.brake if self.pedals else None, "applied_control_mps2": self.uf,
                       "speed_mps": self.v, "position_m": self.s, "frame_ms": interval_ms,
                       "paused": bool(self.paused)})
            self.frame += 1
        if self.planner is not None:
            self.planner.finish_block()
        if self.tracking is not None and not self.learning.personalised:
            self.learning.identified_tracking(self.tracking.identify(self.step_s, self.settings.preview_s),
                                              plan_with=self.settings.advice == "planned")
        if self.cap_bindings:
            rec.event(self.t, "cap_bindings", f"the safety cap lowered the plan's advice on {self.cap_bindings} "
                                              "step(s)")
        scores = self._fuel_scores()
        rec.event(self.t, "block_end", status)
        distance, errors = self.s - self.start_s, self.errors
        frames = np.array(frame_ms[1:] or [0.0])
        return BlockResult(
            name=block.name, condition=block.condition, run=rec.sidecar["run"], status=status, distance_m=distance,
            fuel_ml=self.fuel_ml, mpg=miles_per_gallon(distance, self.fuel_ml),
            rms_error_mps2=float(np.sqrt(np.mean(np.square(errors)))) if errors else float("nan"),
            late_solves=self.late, dropped_frames=self.dropped, frame_ms_p50=float(np.percentile(frames, 50)),
            frame_ms_p99=float(np.percentile(frames, 99)), red_violations=self.violations,
            collisions=count_collisions(np.array(self.gaps)) if self.gaps else 0, cap_bindings=self.cap_bindings,
            bins=self.learning.bins_seen(), learning=self.learning.sidecar(), travel_time_s=self.t,
            fuel_models=scores.fields(distance), fuel_classes=scores.vehicle_class)

    def _fuel_scores(self) -> FuelScores:
        """The frames driven under every fuel model; Eq. 2 alone, with an event, if SUMO fails (the block's
        recording is kept whatever SUMO does)."""
        scoring = self.scenario.world.scoring
        try:
            return score_frames(*self.driven, self.frame_s, self.vp, self.fp, scoring)
        except (RuntimeError, OSError, subprocess.SubprocessError) as exc:
            self.recorder.event(self.t, "fuel_models", f"SUMO's models could not score the block ({exc}): Eq. 2 only")
            return score_frames(*self.driven, self.frame_s, self.vp, self.fp, ScoringConfig(models=("eq2",)))

    def _handle_events(self, events) -> str | None:
        """Device changes, pause, help and quit."""
        for event in events:
            change = self.source.handle_event(event)
            if change == "lost":
                self.paused = "The controller is disconnected: reconnect it to continue."
                self.recorder.event(self.t, "device_lost", self.source.name)
                self.notifications.append(["controller disconnected", 0.0])
            elif change == "returned":
                self.paused = None
                self.recorder.event(self.t, "device_returned", self.source.name)
                self.notifications.append(["controller reconnected", 0.0])
            elif event.type == pygame.KEYDOWN and event.key == pygame.K_p:
                self.paused = None if self.paused else "Press P to continue."
                self.recorder.event(self.t, "pause" if self.paused else "resume", "key P")
            elif event.type == pygame.KEYDOWN and event.key in (pygame.K_h, pygame.K_F1):
                self.help_on = not self.help_on
            elif event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE):
                return "quit"
        return None

    def _close_step(self) -> bool:
        """Record the step that just ended; True when the block is over."""
        measured = self.step_applied / self.frames_per_step
        advised, reading = self.step_state["advised_control_mps2"], None
        if advised is not None:
            reading = self.learning.close_step(self.t, self.step_state["step"], advised, measured)
            self.errors.append(reading.error_mps2)
        self.recorder.beh({**self.step_state, "applied_control_mps2": measured, "fuel_ml": self.step_fuel,
                           **({} if reading is None else {
                               "error_mps2": reading.error_mps2, "error_bin": reading.bin,
                               "residual_mps2": reading.residual_mps2, "saturated": reading.saturated})})
        block = self.block
        return self.t >= block.duration_s - 1e-9 or (block.distance_m > 0 and self.s - self.start_s >= block.distance_m) \
            or (block.end_at_m > 0 and self.s >= block.end_at_m)

    def _begin_step(self) -> None:
        """Take this step's advice (fresh or shifted) and ask for the next step's."""
        late = False
        if self.advising and self.step > 0:
            fresh = self.planner.poll() if self.settings.realtime else self.planner.wait()
            if fresh is not None and self.planner.answered_step == self.step:
                self._take_plan(fresh)
            else:  # late: the planner has not answered for this step yet
                self.plan_index = min(self.plan_index + 1, len(self.plan_controls) - 1)
                self.late, late = self.late + 1, True
                self.recorder.event(self.t, "late_solve", f"step {self.step}: the shifted previous plan is used")
        u = None
        if self.advising:  # a fresh plan's advice is the controller's (after any safety cap)
            u = float(self.plan_controls[self.plan_index]) if late else float(self.advice.control_mps2)
            self.learning.advice_given(u)
        cut = 0.0  # how far the safety layer lowered a fresh plan's advice
        cap_bound = self.advising and not late and self.advice.filtered
        if cap_bound:
            self.cap_bindings += 1
            if self.advice.plan is not None:
                cut = max(float(self.plan_controls[self.plan_index]) - u, 0.0)
        shown = self.shown.begin_step(u, None if self.advice is None else self.advice.plan, self.v, self.t, cut)
        target, light_info = self._target(self.t)
        self.step_state = {
            "onset_s": self.t, "block": self.block.name, "condition": self.block.condition, "step": self.step,
            "position_m": self.s, "speed_mps": self.v, "advised_control_mps2": u, "target_speed_mps": target,
            "advised_speed_mps": shown.speed_mps, "advised_band_low_mps": shown.band_low_mps,
            "advised_band_high_mps": shown.band_high_mps, "preview_s": shown.preview_s,
            "driver_model": self.learning.learner.active if self.advising else None, **light_info,
            "gap_m": None if self.lead is None else self.lead.gap_m(self.s),
            "solve_ms": None if late or self.advice is None else self.advice.solve_ms, "late_solve": late,
            "excitation_mps": self.shown.excitation_at(self.t),
            "cap_bound": cap_bound if self.advising else None}
        if self.advising and not self.planner.pending:
            self._request(self.step + 1, self.t + self.step_s, u)
        if self.lead is not None:
            self.lead.advise(self.road, self.step, self.t, self.step_s)
        self.step_applied = self.step_fuel = 0.0

    def _take_plan(self, advice: Advice) -> None:
        """A fresh plan; its advice is its control ``delay_steps`` on (the ones before are committed)."""
        self.advice = advice
        self.plan_controls = advice.plan.controls_mps2 if advice.plan is not None else np.array([advice.control_mps2])
        self.plan_index = min(self.delay_steps, len(self.plan_controls) - 1) if advice.plan is not None else 0

    def _request(self, step: int, t: float, u: float | None, plan_from_now: bool = False) -> None:
        """Ask for the plan of ``step``, from the state predicted at its start ``t``, with the learner's
        model when personalising (:meth:`BlockLearning.request`)."""
        s, v = (self.s, self.v) if plan_from_now else vehicle_step(self.s, self.v, u, self.step_s, self.vp, SCALAR)
        model, response, last_error = self.learning.request()
        self.delay_steps = 0 if response is None else response.delay_steps
        self.planner.submit(self._observation(step, t, s, v, last_error, response), model)

    def _advance_frame(self) -> None:
        """Read the pedals and integrate one frame (nothing moves while paused)."""
        advised = self.step_state["advised_control_mps2"] if self.step_state else None
        frame_input = FrameInput(self.frame, self.t, self.frame_s, self.step, self.step_frames == 0,
                                 advised if advised is not None else 0.0, self.v, display=self.display)
        self.pedals = self.source.read(frame_input)
        if self.pedals is None and not self.paused:
            self.paused = "The controller is disconnected: reconnect it to continue."
        if self.paused or self.pedals is None:
            return
        self.uf = clip_control(applied_control(self.pedals, self.vp), self.vp)
        fuel = fuel_rate_mlps(self.v, self.uf, self.vp, self.fp, SCALAR) * self.frame_s
        self.driven[0].append(self.v)
        self.driven[1].append(self.uf)
        self.fuel_ml += fuel
        self.step_fuel += fuel
        before = self.s
        self.s, self.v = vehicle_step(self.s, self.v, self.uf, self.frame_s, self.vp, SCALAR)
        self.step_applied += self._measured_control(self.uf)
        for light in self.road.lights_crossed(before, self.s):
            if str(light.phase_at(self.t)) == "red":
                self.violations += 1
                self.recorder.event(self.t, "red_violation", f"light {light.index}")
        if self.lead is not None:
            self.lead.move(self.frame_s)
            self.gaps.append(self.lead.gap_m(self.s))
        self.t += self.frame_s
        self.step_frames = (self.step_frames + 1) % self.frames_per_step
        if self.step_frames == 0:
            self.step += 1

    def _draw(self) -> None:
        """Draw the frame; the cue of the step's first frame goes into its row."""
        shown = self.shown.at(self.t, self.v)
        cue = self.shown.cue_at(shown, self.v, self.uf, self.t)
        if self.step_state is not None:
            self.step_state.setdefault("cue", cue)
        for note in self.notifications:
            note[1] += self.frame_s
        self.notifications = [n for n in self.notifications if n[1] < 3.0]
        light = self.road.next_light(self.s)
        spat = light.spat(self.t) if light is not None else None
        travelled = self.s - self.start_s
        state = HudState(
            block=f"{self.block.name} ({self.block.condition})", condition=self.block.condition,
            remaining_s=self.block.duration_s - self.t, speed_mps=self.v, advised_speed_mps=shown.speed_mps,
            advised_band_low_mps=shown.band_low_mps, advised_band_high_mps=shown.band_high_mps,
            preview_s=shown.preview_s, cue=cue, plan_trace_s=self.settings.plan_trace_s,
            plan_trace_mps=self.shown.trace_at(self.t, self.v, self.settings.plan_trace_s),
            throttle=self.pedals.throttle if self.pedals else 0.0, brake=self.pedals.brake if self.pedals else 0.0,
            position_m=self.s, lead_position_m=self.lead.position_m if self.lead else None,
            light_position_m=spat.stop_line_m if spat else None, light_phase=str(spat.phase) if spat else "none",
            light_countdown_s=spat.time_to_change_s if spat else None,
            mpg=miles_per_gallon(travelled, self.fuel_ml) if travelled > 20 else None,
            notifications=[tuple(n) for n in self.notifications], show_help=self.help_on, paused=self.paused)
        if self.tracking is not None and self.step_state is not None:
            self.tracking.frame(self.frame, shown.speed_mps, self.v, self.uf, spat, self.s)
        if not self.settings.render:
            self.display = state.display()
            return
        self.display = self.hud.draw(state)
        self.hud.present()

    def _measured_control(self, uf: float) -> float:
        """The applied control as the session measures it: from the pedals, or from noisy speed."""
        if self.kalman is None:
            return uf
        speed, accel = self.kalman.update(self.v + float(self.noise.normal(0.0, self.settings.speed_noise_mps)))
        return kalman_applied_control(speed, accel, self.vp)

    def _target(self, t: float) -> tuple[float, dict]:
        """The Eq. 4 target towards the light the plan works towards, and the light the HUD shows."""
        light = self.road.next_light(self.s)
        if light is None:
            return self.vp.v_max_mps, {"next_light": 0, "light_phase": "none", "light_countdown_s": None}
        planned = self.road.light_to_plan_for(self.s, self.v, t, self.settings.look_past_s).spat(t)
        aim = target_speed(planned.stop_line_m - self.s, self.v, planned.green_windows(), self.vp.v_min_mps,
                           self.vp.v_max_mps, self.target_config)
        spat = light.spat(t)
        return aim.speed_mps, {"next_light": light.index, "light_phase": str(spat.phase),
                               "light_countdown_s": spat.time_to_change_s}

    def _screenshot(self, name: str) -> None:
        self.settings.screenshot_dir.mkdir(parents=True, exist_ok=True)
        pygame.image.save(self.hud.screen, str(self.settings.screenshot_dir / f"{name}.png"))


def summary_lines(result: BlockResult) -> list[str]:
    mpg = "-" if not math.isfinite(result.mpg) else f"{result.mpg:.1f}"
    return [f"fuel economy: {mpg} mpg over {result.distance_m:.0f} m",
            f"tracking error (RMS): {result.rms_error_mps2:.2f} m/s²" if math.isfinite(result.rms_error_mps2)
            else "no advice in this block",
            f"red lights run: {result.red_violations}"]
