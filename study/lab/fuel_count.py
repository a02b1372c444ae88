"""The gate's second count: the closed-loop fuel each driver model predicts (docs/design.md §11.9).

The held-out count (:mod:`drivermodel.gate`) asks whether the personal model predicts
the participant's applied control better than the population's. That a model predicts
better does not make the advice planned with it save fuel: a plan through an identified
lag changes what the HUD draws, and a receding-horizon plan can lead its reader into
oscillation that no single plan shows. So before a block that may personalise, the
participant as their own tracking of the drawn marker predicts them
(:class:`drivermodel.twin.MarkerTracker`, identified in closed loop in the practice)
drives the block's own lights behind the same simulated car, once with the SMPC planning
through the personal model and once with the population's, on common random noise, and
reads what each plan draws, as the HUD draws it (:class:`study.lab.advice_shown.AdviceShown`).
The personal model may plan in the block only if it predicts more mpg: advice kept no
worse than the baseline under the model of the person who follows it (Grand-Clément &
Pauphilet, arXiv 2209.01874; ``../shared/anchors/advice.md``). Without a model of the
participant's tracking (none identified, or one whose gain lies at the bound of
``drivermodel.response.GAIN_RANGE``, a mis-identification rather than a tracker) there is
nothing to predict with, and the count is lost: personalisation is a hypothesis the
person's own model has to win.
"""

from dataclasses import dataclass, replace

import numpy as np

from drivermodel.personal import PlanningModel
from drivermodel.response import GAIN_RANGE, ResponseModel, ResponsePredictor
from drivermodel.tracking import SAMPLE_S
from drivermodel.twin import MarkerTracker
from sim.backend import SCALAR
from sim.fuel import fuel_rate_mlps, miles_per_gallon
from sim.lights import Road
from sim.messages import Advice, Observation
from sim.vehicle import clip_control, resistance_mps2, step as vehicle_step
from study.lab.advice_shown import AdviceShown
from study.lab.lead import LeadCar
from study.lab.planner import DriverModelInUse, PlanningSetup, build_controller

TWIN_SEEDS = 2
"""Noise paths the modelled participant drives under each model (common to both)."""
TWIN_STREAM = 7
"""Stream identifier of the modelled participant's noise in the block seed."""
WIN_MARGIN = 1e-3
"""The share of the population's predicted mpg the personal model must beat it by: a tie
(the same model under two problem graphs differs by ~1e-9 mpg) is no win."""


@dataclass(frozen=True)
class FuelCount:
    """The fuel count of one block: each model's predicted mpg on the block's lights.

    Attributes
    ----------
    duration_s : float
        How long the modelled participant drove (the block's start).
    seeds : tuple of int
        The noise paths' seeds (one drive under each model per seed).
    personal_mpg, population_mpg : tuple of float
        Predicted mpg per seed, planning through the personal model and with the population's
        (empty when not driven).
    reason : str
        Why the count was lost without driving ("" when driven).
    """

    duration_s: float
    seeds: tuple[int, ...]
    personal_mpg: tuple[float, ...]
    population_mpg: tuple[float, ...]
    reason: str = ""

    @property
    def passed(self) -> bool:
        """The personal model wins: its mean predicted mpg beats the population's by :data:`WIN_MARGIN`."""
        if not self.personal_mpg:
            return False
        return float(np.mean(self.personal_mpg)) > (1.0 + WIN_MARGIN) * float(np.mean(self.population_mpg))

    def to_json(self) -> dict:
        return {"duration_s": self.duration_s, "seeds": list(self.seeds),
                "personal_mpg": [round(x, 3) for x in self.personal_mpg],
                "population_mpg": [round(x, 3) for x in self.population_mpg], "passed": self.passed,
                "reason": self.reason or None}


def tracking_unusable(tracking: ResponseModel | None) -> str:
    """Why ``tracking`` cannot stand for the participant in the count ("" when it can)."""
    if tracking is None:
        return "no tracking of the marker was identified"
    low, high = GAIN_RANGE
    if not low < tracking.gain < high:
        return (f"the tracking's gain {tracking.gain:g} lies at the bound of {low:g}-{high:g}, "
                "a mis-identification rather than a tracker")
    return ""


class PlanningThroughResponse:
    """An MPC controller told the driver's response and residual, as the lab's planner is.

    The lab gives the personalised SMPC the residual against the response it plans
    through and that response's lagged advice (``study.lab.learning.BlockLearning.request``);
    this controller keeps the response's state from the advice it gave and the applied
    controls it is told (:meth:`advise` with the last step's mean applied control).
    """

    def __init__(self, controller, response: ResponseModel):
        self.controller, self.model = controller, response
        self._predictor = ResponsePredictor(response.delay_steps)
        self._given: float | None = None

    @property
    def delay_steps(self) -> int:
        return min(self.model.delay_steps, self.controller.config.horizon_steps - 1)

    def advise(self, obs: Observation, applied_mps2: float | None) -> Advice:
        residual = None
        if self._given is not None:
            residual = applied_mps2 - self._predictor.advance(self._given, self.model)
        lagged = self._predictor.lagged_mps2
        advice = self.controller.advise(replace(obs, last_error_mps2=residual,
                                                response=self.model.response(0.0 if lagged is None else lagged)))
        self._given = advice.control_mps2
        return advice


class PlanningAsConfigured:
    """An MPC controller planning with its configured model: told the raw error u^f - u."""

    delay_steps = 0

    def __init__(self, controller):
        self.controller = controller
        self._given: float | None = None

    def advise(self, obs: Observation, applied_mps2: float | None) -> Advice:
        error = None if self._given is None else applied_mps2 - self._given
        advice = self.controller.advise(replace(obs, last_error_mps2=error))
        self._given = advice.control_mps2
        return advice


@dataclass(frozen=True)
class CountSetting:
    """Where the fuel count drives: the block's planner, lights, car ahead and advice.

    Attributes
    ----------
    planning : PlanningSetup
        The block's planner (condition ``personalised``), as the session read it: its
        scenario, driver model and lights (seed).
    lead_scenario : Scenario
        The block's scenario, whose GLOSA drives the simulated car ahead (as in the block).
    lead_gap_m : float
        That car's start ahead (0: none).
    advice : str
        How the HUD draws the plan (``followable`` or ``planned``).
    preview_s : float
        The marker's look-ahead, and the nominal tracker's time to close the gap.
    duration_s : float
        How much of the block to drive (whole control steps).
    look_past_s : float
        As the block's planner looks past a green it is about to cross
        (``sim.lights.Road.light_to_plan_for``; 0: never).
    marker_share : float
        As the block's HUD draws the followable marker (``AdviceShown``'s ``share``).
    lead_driving : str
        How the car ahead drives (``glosa`` or ``none``), as in the block.
    """

    planning: PlanningSetup
    lead_scenario: object
    lead_gap_m: float
    advice: str
    preview_s: float
    duration_s: float
    look_past_s: float = 0.0
    marker_share: float = 1.0
    lead_driving: str = "glosa"

    @property
    def world(self):
        """The planner's world: its vehicle, fuel, road and step."""
        return self.planning.scenario.world

    @property
    def steps(self) -> int:
        """The control steps driven: ``duration_s`` in whole steps (at least one)."""
        return max(1, int(round(self.duration_s / self.world.step_s)))


def count_fuel(setting: CountSetting, model: PlanningModel, response: ResponseModel,
               tracking: ResponseModel | None) -> FuelCount:
    """Predict the block's mpg under the personal and the population model (module docstring).

    Parameters
    ----------
    setting : CountSetting
    model : PlanningModel
        The personal model's bins and chain (its ``driver_response`` is not used: ``response`` is).
    response : ResponseModel
        The response the personal model plans through.
    tracking : ResponseModel or None
        The participant's tracking of the marker, identified in closed loop: the modelled
        participant who drives both (the count is lost undriven when it is unusable,
        :func:`tracking_unusable`).
    """
    duration_s = setting.steps * setting.world.step_s
    unusable = tracking_unusable(tracking)
    if unusable:
        return FuelCount(duration_s, (), (), (), reason=unusable)
    seeds = tuple(range(TWIN_SEEDS))
    personal, population = [], []
    for seed in seeds:
        for planned, out in ((True, personal), (False, population)):
            controller = build_controller(setting.planning)
            if planned:
                DriverModelInUse(controller).use(model)
                controller = PlanningThroughResponse(controller, response)
            else:
                controller = PlanningAsConfigured(controller)
            rng = np.random.default_rng([setting.planning.seed, TWIN_STREAM, seed])
            out.append(modelled_mpg(setting, controller, MarkerTracker(tracking, setting.preview_s, SAMPLE_S, rng)))
    return FuelCount(duration_s, seeds, tuple(personal), tuple(population))


def modelled_mpg(setting: CountSetting, controller, tracker: MarkerTracker) -> float:
    """The mpg of one modelled drive: each control step the controller plans
    (``controller.advise(observation, last step's mean applied control)``, and its
    ``delay_steps``), and the tracker reads the marker the HUD would draw every ``SAMPLE_S``."""
    world = setting.world
    vp, fp, dt = world.vehicle, world.fuel, world.step_s
    steps, samples = setting.steps, max(1, int(round(dt / SAMPLE_S)))
    h = dt / samples
    s, v = world.fleet.initial_positions_m[0], world.fleet.initial_speed_mps
    start, fuel_ml, applied = s, 0.0, None
    road = Road(world.road, setting.planning.seed, s + 40.0 * setting.duration_s + 2e3)
    shown = AdviceShown(setting.advice, setting.preview_s, vp, dt, share=setting.marker_share)
    lead = LeadCar(setting.lead_scenario, s, v, setting.lead_gap_m, setting.lead_driving) \
        if setting.lead_gap_m > 0 else None
    for k in range(steps):
        t = k * dt
        light = road.light_to_plan_for(s, v, t, setting.look_past_s)
        ahead = None if lead is None else lead.message(t)
        obs = Observation(vehicle=1, step=k, time_s=t, step_s=dt, position_m=s, speed_mps=v,
                          spat=light.spat(t) if light is not None else None, predecessor=ahead, last_error_mps2=None)
        advice = controller.advise(obs, applied)
        u = advice.control_mps2
        cut = 0.0
        if advice.filtered and advice.plan is not None:  # as the block lowers the drawn plan by the cap's cut
            cut = max(float(advice.plan.controls_mps2[min(controller.delay_steps, advice.plan.controls_mps2.size - 1)])
                      - u, 0.0)
        shown.begin_step(u, advice.plan, v, t, cut)
        if lead is not None:
            lead.advise(road, k, t, dt)
        total = 0.0
        for i in range(samples):
            marker = shown.at(t + i * h, v).speed_mps
            uf = clip_control(float(resistance_mps2(v, vp)) + tracker.net_mps2(marker, v), vp)
            fuel_ml += fuel_rate_mlps(v, uf, vp, fp, SCALAR) * h
            s, v = vehicle_step(s, v, uf, h, vp, SCALAR)
            if lead is not None:
                lead.move(h)
            total += uf
        applied = total / samples
    return float(miles_per_gallon(s - start, fuel_ml))

