"""The MPC family: ideal, passive, smpc, ce, frozen and oracle share one problem.

Each step the controller computes the Eq. 4 target, asks its error model for
scenarios, solves the Eq. 3/Eq. 7 problem warm-started from its shifted previous plan,
advises the first control, and shares over V2V the trajectory it expects (its
scenarios' planned speeds, probability-weighted). The problem is built
once per scenario capacity (1, 8, 16, 24, 32, 48, 64 by default) and reused; fewer scenarios
are padded with weight 0.

Two safeguards (docs/design.md §3.5):

* **Standstill restart.** Below ``restart_below_mps`` the problem is solved again from
  u = +1 m/s^2 and the better optimum kept: IPOPT-like local solvers otherwise find
  "stay stopped" stationary points.
* **Fallback.** If the fast solver fails, a smoother solve and then IPOPT continue from
  where it stopped; if those fail too, the advice is the shifted previous plan capped by GLOSA's safe-stopping
  and gap rules (or GLOSA alone when there is no plan left). Each is logged as an event
  and counted.

**The driver's response** (docs/design.md §11.3). An observation may carry the driver's
identified response (``sim.messages.DriverResponse``: delay, lag, gain). The controller
then plans through it: the advice given that the driver has yet to act on is committed,
the problem rolls the lag and gain out, and the measured residual is read in the error
bins as it comes. Without one it plans as before, for ``MpcConfig.reaction_steps``.

**The drawn speed as the decision** (``MpcConfig.marker_tracking_s`` > 0, docs/design.md
§11.7). The controller plans the markers a HUD draws, for a participant who tracks them
(:mod:`assist.mpc_problem`); a driver without an identified response is the nominal
tracker (no delay, no lag, gain 1). Its advice is the tracker's command for the marker now
drawn (what the participant is expected to apply, an acceleration as every advice is),
and the plan's ``advised_speeds_mps`` are the markers, one per control step.
"""

from collections import deque
from dataclasses import dataclass

import numpy as np

from assist.error_models import ErrorModel, Scenarios, rebinned
from assist.glosa import GlosaController
from assist.mpc_problem import MpcProblem, MpcWeights, ProblemData
from assist.scenario_tree import MAX_HORIZON_STEPS, TreeConfig
from assist.smoothing import SmoothOps
from assist.solvers import SOLVER_NAMES, SolveResult, make_solver
from assist.target import TargetSpeedConfig, target_speed
from drivermodel.bins import ErrorBins
from drivermodel.chain import MarkovChain
from drivermodel.estimation import TransitionEstimator
from sim.fuel_fit import OBJECTIVES
from sim.messages import Advice, DriverResponse, Observation, Plan
from sim.params import FuelParams, VehicleParams
from sim.validation import require
from sim.vehicle import resistance_mps2, speed_after_holding_mps, step as vehicle_step

MPC_CONTROLLERS = ("ideal", "passive", "smpc", "ce", "frozen", "oracle")
MAX_CAPACITY = 256
"""Largest scenario capacity a problem may be built for."""
BAND_QUANTILES = (0.1, 0.9)
"""Probabilities of the scenario-speed quantiles that bound a plan's speed band (``Plan.speed_low_mps``)."""


@dataclass(frozen=True)
class MpcConfig:
    """Settings of the MPC family (the values the paper omits are this project's).

    Attributes
    ----------
    horizon_steps : int
        M = T / Delta t (paper: T = 5 s, so 10).
    weights : MpcWeights
    smoothing : SmoothOps
        The optimiser's smoothing of the zeta switch and of v = 0.
    discount_per_step : float
        alpha of Eq. 7's c4 / (1 + alpha j).
    discounted : tuple of str
        Controllers that use the discount. Default: all alike. The paper discounts only
        its SMPC; ``("smpc",)`` is that ablation.
    tree : TreeConfig
        The SMPC's scenario tree.
    solver : str
        ``sqp`` (fast, falls back to IPOPT) or ``ipopt`` (the reference).
    continuation_mps2 : tuple of float
        Wider zeta widths the ``sqp`` solver solves first (continuation); empty for none.
    capacities : tuple of int
        Scenario capacities the problem is built for.
    restart_below_mps : float
        Speed below which a second solve starts from u = +1 m/s^2.
    safety_filter : bool
        Cap the advice by GLOSA's car-following rule (a 1.5 s time gap, capped by Gipps'
        safe speed for a driver who reacts ``GlosaConfig.reaction_s`` late). The paper's
        gap term R keeps a constant 10 m spacing at equal speeds (a 0.3 s time gap at
        20 m/s): safe for the paper's drivers, but drivers who react late (the ``human``
        driver, a participant) run into the car ahead. Off by default, as in the paper;
        the lab's protocols turn it on.
    reaction_steps : int
        Control steps the driver acts late; the advice is planned for the step it will be
        acted on. The plan's first ``reaction_steps`` controls are fixed to the advice
        already given, the advice shown is the plan's control after them, and the
        driver's error is measured against the advice it is acting on (a predictor for a
        known input delay). 0, as in the paper, plans for a driver who acts at once.
        An observation's ``response`` (its ``delay_steps``, clipped to horizon_steps - 1)
        takes its place.
    marker_tracking_s : float
        > 0: plan the drawn speeds for a participant who closes the gap to them in this
        many seconds (the HUD's preview; the marker formulation of
        :mod:`assist.mpc_problem`). 0, the default, plans the acceleration (the paper).
    fuel_model : str
        The fuel the cost prices: ``eq2``, the paper's (the default); ``hbefa4`` or
        ``phemlight5``, the smooth fit of that SUMO model; ``sumo``, the mean of both fits;
        or ``sumo-max``, their smooth maximum (:mod:`sim.fuel_fit`, docs/design.md §3.10).
    """

    horizon_steps: int = 10
    weights: MpcWeights = MpcWeights()
    smoothing: SmoothOps = SmoothOps()
    discount_per_step: float = 0.2
    discounted: tuple[str, ...] = MPC_CONTROLLERS
    tree: TreeConfig = TreeConfig()
    solver: str = "sqp"
    continuation_mps2: tuple[float, ...] = ()
    capacities: tuple[int, ...] = (1, 8, 16, 24, 32, 48, 64)
    restart_below_mps: float = 1.0
    safety_filter: bool = False
    reaction_steps: int = 0
    marker_tracking_s: float = 0.0
    fuel_model: str = "eq2"

    def __post_init__(self):
        require(1 <= self.horizon_steps <= MAX_HORIZON_STEPS, "horizon_steps", f"an integer in 1..{MAX_HORIZON_STEPS}",
                self.horizon_steps)
        require(self.discount_per_step >= 0, "discount_per_step", "a number >= 0", self.discount_per_step)
        require(all(c in MPC_CONTROLLERS for c in self.discounted), "discounted",
                "names among " + ", ".join(MPC_CONTROLLERS), list(self.discounted))
        require(self.solver in SOLVER_NAMES, "solver", "one of " + ", ".join(SOLVER_NAMES), self.solver)
        require(len(self.capacities) >= 1 and all(a < b for a, b in zip(self.capacities, self.capacities[1:]))
                and self.capacities[0] >= 1 and self.capacities[-1] <= MAX_CAPACITY, "capacities",
                f"increasing integers in 1..{MAX_CAPACITY}", list(self.capacities))
        require(all(w > 0 for w in self.continuation_mps2), "continuation_mps2", "widths > 0 (m/s^2)",
                list(self.continuation_mps2))
        require(self.restart_below_mps >= 0, "restart_below_mps", "a number >= 0", self.restart_below_mps)
        require(0 <= self.reaction_steps < self.horizon_steps, "reaction_steps",
                "an integer >= 0 and below horizon_steps", self.reaction_steps)
        require(self.fuel_model in OBJECTIVES, "fuel_model", "one of " + ", ".join(OBJECTIVES),
                self.fuel_model)
        require(self.marker_tracking_s == 0 or 0.5 <= self.marker_tracking_s <= 10, "marker_tracking_s",
                "0 (the acceleration is planned) or a time in [0.5, 10] s", self.marker_tracking_s)


class ProblemLibrary:
    """MPC problems and their solvers, built on first use and shared by all vehicles.

    CasADi objects are built inside the process that uses them and never pickled.
    """

    _problems: dict = {}
    _solvers: dict = {}

    @classmethod
    def get(cls, vehicle: VehicleParams, fuel: FuelParams, config: MpcConfig, step_s: float, capacity: int,
            solver: str, with_response: bool = False, delay_steps: int = 0) -> tuple[MpcProblem, object]:
        """The problem for ``capacity`` scenarios and its solver: ``sqp``, ``ipopt``,
        ``sqp-rescue`` (sqp through a twice smoother problem first) or ``ipopt-backup``
        (IPOPT with warm-start settings); the last two continue from a failed solve.
        ``with_response``: the problem that rolls a driver's lag and gain out. The marker
        formulation (``config.marker_tracking_s``) is built per ``delay_steps``."""
        tracking = config.marker_tracking_s
        delay = delay_steps if tracking else 0
        key = (vehicle, fuel, config.weights, config.smoothing, config.horizon_steps, step_s, capacity, with_response,
               tracking, delay, config.fuel_model)
        if key not in cls._problems:
            cls._problems[key] = MpcProblem(vehicle, fuel, config.weights, config.smoothing,
                                            config.horizon_steps, step_s, capacity, with_response, tracking, delay,
                                            config.fuel_model)
        options = {"sqp": {"continuation": config.continuation_mps2},
                   "sqp-rescue": {"continuation": (2.0 * config.smoothing.zeta_width_mps2,)},
                   "ipopt-backup": {"warm_start": True}}
        solver_key = (key, solver, config.continuation_mps2)
        if solver_key not in cls._solvers:
            kind = {"ipopt-backup": "ipopt", "sqp-rescue": "sqp"}.get(solver, solver)
            cls._solvers[solver_key] = make_solver(kind, cls._problems[key], **options.get(solver, {}))
        return cls._problems[key], cls._solvers[solver_key]


def solve_with_rescue(vehicle: VehicleParams, fuel: FuelParams, config: MpcConfig, step_s: float,
                      data: ProblemData, starts: list[np.ndarray]) -> tuple[SolveResult | None, float, list[str]]:
    """Solve one MPC problem as the controllers do: the best of ``starts``, rescued if it fails.

    The fast solver stalls at the zeta kink on a few per cent of problems. From its best
    stopping point, ``sqp-rescue`` solves a twice smoother problem and then the problem
    itself, which clears about two thirds of them in a couple of milliseconds; IPOPT
    warm-started from where that stopped clears the rest.

    Returns
    -------
    (result or None, total solve time in ms, events)
    """
    capacity = next(c for c in config.capacities if c >= data.errors_mps2.shape[0])
    # a driver with a lag or a gain needs the problem that rolls them out; others get exactly the paper's
    through_response = data.driver_response or data.lag_factor != 0.0 or data.gain != 1.0 or \
        config.marker_tracking_s > 0
    response = {"with_response": True, "delay_steps": data.committed_mps2.size} if through_response else {}
    events, solve_ms = [], 0.0
    chain = [config.solver] + (["sqp-rescue", "ipopt-backup"] if config.solver == "sqp" else [])
    failed: SolveResult | None = None
    for solver_name in chain:
        problem, solver = ProblemLibrary.get(vehicle, fuel, config, step_s, capacity, solver_name, **response)
        params = problem.pack(data)
        lower, upper = problem.control_bounds(data.errors_mps2, data.committed_mps2, data.lag_factor, data.gain,
                                              saturating=through_response,
                                              first_marker_cap_mps=data.first_marker_cap_mps)
        limits = problem.speed_limits(data.committed_mps2.size)
        best: SolveResult | None = None
        for x0 in starts if failed is None else [failed.controls_mps2]:
            if config.marker_tracking_s > 0:  # a start within the markers' bounds (the cap may have moved them)
                x0 = np.clip(x0, lower, upper)
            result = solver.solve(params, lower, upper, x0, limits)
            solve_ms += result.solve_ms
            if result.success and (best is None or result.objective < best.objective):
                best = result
            elif not result.success and np.all(np.isfinite(result.controls_mps2)) and \
                    (failed is None or result.objective < failed.objective):
                failed = result
        if best is not None:
            return best, solve_ms, events
        events.append(f"{solver_name} failed: {result.status}")
        if failed is None:
            failed = SolveResult(starts[0], np.inf, False, 0, "no finite point", 0.0)
    return None, solve_ms, events


class MpcController:
    """One vehicle's MPC controller of kind ``kind`` (one of :data:`MPC_CONTROLLERS`).

    Parameters
    ----------
    kind : str
    vehicle, fuel : VehicleParams, FuelParams
    config : MpcConfig
    target : TargetSpeedConfig
    error_model : ErrorModel
        What the controller assumes about future errors.
    bins : ErrorBins
        Bins in which the measured error is read (the tree's root).
    step_s : float
    fallback : GlosaController
        Safe rules used when the solvers fail.
    estimator : TransitionEstimator, optional
        Learns the driver's chain from the measured error bins; every step the error
        model (if it uses a chain) plans with the current estimate.

    The controller remembers the last ``horizon_steps`` advice it gave (oldest first): a
    driver's delay is planned for up to ``horizon_steps - 1`` steps, leaving the plan at
    least one free control.
    """

    def __init__(self, kind: str, vehicle: VehicleParams, fuel: FuelParams, config: MpcConfig,
                 target: TargetSpeedConfig, error_model: ErrorModel, bins: ErrorBins, step_s: float,
                 fallback: GlosaController, estimator: TransitionEstimator | None = None):
        require(kind in MPC_CONTROLLERS, "controller", "one of " + ", ".join(MPC_CONTROLLERS), kind)
        self.kind, self.vehicle, self.fuel, self.config = kind, vehicle, fuel, config
        self.target_config, self.error_model, self.bins, self.step_s = target, error_model, bins, step_s
        self.fallback, self.estimator = fallback, estimator
        self.discount = config.discount_per_step if kind in config.discounted else 0.0
        self._previous: np.ndarray | None = None
        self._shifts = 0  # steps the previous plan has been shifted by fallbacks
        self._given: deque[float] = deque(maxlen=config.horizon_steps)  # the latest advice, oldest first
        self._markers: deque[float] = deque(maxlen=config.horizon_steps)  # the markers drawn (marker formulation)
        self._previous_delay = 0  # committed controls at the head of the previous plan
        self.recorder = None  # optional callable(problem_data, scenarios) for benchmarks

    def forget_plan(self) -> None:
        """Start the next solve cold (no warm start from a previous plan)."""
        self._previous = None

    def advise(self, obs: Observation) -> Advice:
        M, dt = self.config.horizon_steps, self.step_s
        target, line, closed = self._target_and_stop_line(obs)
        lead_s = lead_v = None
        if obs.predecessor is not None:
            lead_s, lead_v = obs.predecessor.predicted(obs.time_s + dt * np.arange(1, M + 1))
        response = obs.response
        # with a response, the observation's error is already the residual against it
        error = obs.last_error_mps2 if response is not None else self._acted_on_error(obs.last_error_mps2)
        root = self.bins.zero_bin if error is None else int(self.bins.bin_of(error))
        if self.estimator is not None and error is not None:
            self.estimator.update(root)
            if hasattr(self.error_model, "update_chain"):
                self.error_model.update_chain(self.estimator.chain())
        scenarios = self._fit_capacity(self.error_model.scenarios(obs.step, root, M))
        committed = self._committed(self._delay_steps(response))
        given_response = response is not None or self.tracking
        if response is None:
            response = DriverResponse.identity()
        previous = self._given[-1] if self._given else 0.0
        cap = self._following_cap(obs)
        marker_cap = np.inf
        if self.tracking:  # the marker last drawn, for the high-pass of the markers; the cap inside the plan
            previous = self._markers[-1] if self._markers else obs.speed_mps
            marker_cap = self.marker_for(cap, obs.speed_mps) if np.isfinite(cap) else np.inf
        data = ProblemData(obs.position_m, obs.speed_mps, target, lead_s, lead_v, line, closed,
                           scenarios.errors_mps2, scenarios.weights, self.discount, committed,
                           lag_factor=response.lag_factor, gain=response.gain, lagged_mps2=response.lagged_mps2,
                           previous_advice_mps2=previous, driver_response=given_response,
                           first_marker_cap_mps=marker_cap)
        if self.recorder is not None:
            self.recorder(data, scenarios)
        result, solve_ms, events = self._solve(data, obs.speed_mps)
        if result is None:
            return self._given_advice(self._fall_back(obs, target, solve_ms, scenarios.size, events,
                                                      self._delay_steps(obs.response)), obs.speed_mps)
        self._previous, self._previous_delay, self._shifts = result.controls_mps2, committed.size, 0
        control, filtered = float(result.controls_mps2[committed.size]), False
        if self.tracking:  # the cap bound the plan's first marker
            filtered = control >= marker_cap - 1e-6
            control = min(self.command_for(control, obs.speed_mps), cap)
        elif np.isfinite(cap):
            control, filtered = min(control, cap), cap < control
        advice = Advice(control_mps2=control, target_speed_mps=target, filtered=filtered,
                        plan=self._expected_plan(obs, result, scenarios, control), solve_ms=solve_ms,
                        scenarios=scenarios.size, covered_probability=scenarios.covered_probability,
                        events=tuple(events))
        return self._given_advice(advice, obs.speed_mps)

    def _following_cap(self, obs: Observation) -> float:
        """The safety layer's cap on the advice (docs/design.md §8), inf without one; under a
        response the cap is on the applied control, which is g times the advice acted on. A plan
        of markers that keeps a time gap is capped by the safe speed alone (§8.1)."""
        if not (self.config.safety_filter and obs.predecessor is not None):
            return np.inf
        cap = self.fallback.following_cap_mps2(obs, safe_only=self.tracking and self.config.weights.time_gap_s > 0)
        return cap / obs.response.gain if obs.response is not None else cap

    @property
    def tracking(self) -> bool:
        """Whether this controller plans the drawn markers (the marker formulation)."""
        return self.config.marker_tracking_s > 0

    def command_for(self, marker_mps: float, speed_mps: float) -> float:
        """The nominal tracker's command for a marker seen at a speed: resistance plus closing the gap
        in ``marker_tracking_s`` (the marker formulation's u_j, docs/design.md §11.7)."""
        return float(resistance_mps2(speed_mps, self.vehicle) + (marker_mps - speed_mps) / self.config.marker_tracking_s)

    def marker_for(self, command_mps2: float, speed_mps: float) -> float:
        """The marker whose nominal command at ``speed_mps`` is ``command_mps2`` (the inverse of
        :meth:`command_for`), >= 0."""
        return speed_after_holding_mps(speed_mps, command_mps2, self.config.marker_tracking_s, self.vehicle)

    def use_driver_model(self, bins: ErrorBins, chain: MarkovChain | None = None) -> None:
        """Plan with these error bins and this chain from the next step (docs/design.md §11.2).

        The measured error is read in ``bins`` (the tree's root), and the error model
        plans in them: its bin values become ``bins``' and its cached trees are dropped.
        ``chain`` (over ``bins``) replaces the error model's chain; ``None`` keeps it. A
        controller that learned the chain itself (``estimator``) stops learning: its counts
        are in the old bins, and whoever supplies the driver model now learns it.

        Raises
        ------
        sim.validation.InvalidField
            If ``chain`` is not over as many bins as ``bins``.
        """
        current = getattr(self.error_model, "chain", None)
        size = chain.size if chain is not None else (current.size if current is not None else bins.size)
        require(size == bins.size, "chain", f"a chain over the {bins.size} bins", size)
        self.bins = bins
        self.error_model = rebinned(self.error_model, bins)
        if chain is not None and hasattr(self.error_model, "update_chain"):
            self.error_model.update_chain(chain)
        self.estimator = None

    def _delay_steps(self, response: DriverResponse | None) -> int:
        """Steps the driver acts late: the response's delay (at most horizon_steps - 1), else ``reaction_steps``."""
        if response is None:
            return self.config.reaction_steps
        return min(int(response.delay_steps), self.config.horizon_steps - 1)

    def _committed(self, delay_steps: int) -> np.ndarray:
        """The advice given that the driver has yet to act on: the latest ``delay_steps`` (fewer at the start)."""
        given = list(self._given)
        return np.array(given[-delay_steps:] if delay_steps else [])

    def _acted_on_error(self, last_error_mps2: float | None) -> float | None:
        """The last step's error against the advice the driver was acting on then.

        The episode measures the error against the advice of the same step; a driver who
        acts ``reaction_steps`` late was following the advice given that many steps before.
        """
        d = self.config.reaction_steps
        if d == 0 or last_error_mps2 is None or len(self._given) <= d:
            return last_error_mps2
        applied = self._given[-1] + last_error_mps2
        return applied - self._given[-1 - d]

    def _given_advice(self, advice: Advice, speed_mps: float) -> Advice:
        """Remember the advice shown, which the plans of the next steps must keep to (and, planning
        markers, the marker drawn for it at ``speed_mps``)."""
        self._given.append(advice.control_mps2)
        if self.tracking:
            self._markers.append(self.marker_for(advice.control_mps2, speed_mps))
        return advice

    def _target_and_stop_line(self, obs: Observation):
        """Eq. 4 target, the stop line, and which planned states must stay behind it."""
        M, dt, vp = self.config.horizon_steps, self.step_s, self.vehicle
        if obs.spat is None:
            return vp.v_max_mps, obs.position_m + 1e4, np.zeros(M, dtype=bool)
        distance = obs.spat.stop_line_m - obs.position_m
        aim = target_speed(distance, obs.speed_mps, obs.spat.green_windows(), vp.v_min_mps, vp.v_max_mps,
                           self.target_config)
        if aim.crosses_now:
            closed = np.zeros(M, dtype=bool)
        else:
            opens = aim.window.opens_s if aim.window is not None else np.inf
            # the state after step j is at (j + 1) dt; keeping it behind the line up to the first
            # state at or after the green opens guarantees no crossing before the green
            closed = dt * np.arange(M) < opens
        return aim.speed_mps, obs.spat.stop_line_m, closed

    def _fit_capacity(self, scenarios: Scenarios) -> Scenarios:
        """Keep the most probable scenarios if there are more than the largest capacity."""
        limit = self.config.capacities[-1]
        if scenarios.size <= limit:
            return scenarios
        keep = np.argsort(-scenarios.weights, kind="stable")[:limit]
        w = scenarios.weights[keep]
        covered = None if scenarios.covered_probability is None else scenarios.covered_probability * w.sum()
        return Scenarios(scenarios.errors_mps2[keep], w / w.sum(), covered)

    def _solve(self, data: ProblemData, speed_mps: float):
        """Solve from the shifted previous plan (and, when standing, from u = +1 too)."""
        if self.tracking:
            return solve_with_rescue(self.vehicle, self.fuel, self.config, self.step_s, data,
                                     self._marker_starts(data.committed_mps2, speed_mps))
        start = np.zeros(self.config.horizon_steps) if self._previous is None else \
            np.append(self._previous[1:], self._previous[-1])
        starts = [start] + ([np.ones_like(start)] if speed_mps < self.config.restart_below_mps else [])
        return solve_with_rescue(self.vehicle, self.fuel, self.config, self.step_s, data, starts)

    def _marker_starts(self, committed: np.ndarray, speed_mps: float) -> list[np.ndarray]:
        """Starts of the marker formulation: the committed commands, then the previous plan's markers
        shifted (or the speed held), and, when standing, markers that ask for +1 m/s^2 too."""
        free = self.config.horizon_steps - committed.size
        if self._previous is None:
            markers = np.full(free, speed_mps)
        else:
            before = self._previous[self._previous_delay:]
            shifted = np.append(before[1:], before[-1])
            markers = np.concatenate((shifted, np.full(max(free - shifted.size, 0), shifted[-1])))[:free]
        starts = [np.concatenate((committed, markers))]
        if speed_mps < self.config.restart_below_mps:
            starts.append(np.concatenate((committed, np.full(free, speed_mps + self.config.marker_tracking_s))))
        return starts

    def _fall_back(self, obs: Observation, target: float, solve_ms: float, count: int, events: list,
                   delay_steps: int) -> Advice:
        """The shifted previous plan, capped by GLOSA's safe rules; GLOSA alone once it runs out.

        Of the shifted plan, the control the driver will act on is the one ``delay_steps`` on.
        """
        safe = self.fallback.advise(obs).control_mps2
        if self.tracking:  # the markers of a plan are not controls: the safe rules alone
            self._previous = None
        if self._previous is not None and self._shifts < self.config.horizon_steps - 1:
            self._previous = np.append(self._previous[1:], self._previous[-1])
            self._shifts += 1
            acted_on = min(delay_steps, self._previous.size - 1)
            control = min(float(self._previous[acted_on]), safe)
            events.append("fallback: shifted previous plan, capped by safe stopping")
        else:
            self._previous = None
            control = safe
            events.append("fallback: safe stopping rules")
        return Advice(control_mps2=control, target_speed_mps=target, solve_ms=solve_ms, scenarios=count,
                      fallback=True, events=tuple(events))

    def _expected_plan(self, obs: Observation, result: SolveResult, scenarios: Scenarios, advice_mps2: float
                       ) -> Plan:
        """The trajectory this controller expects: its scenarios' planned speeds, probability-weighted.

        This is what the vehicle behind receives over V2V, so an oracle or an SMPC shares what it
        expects the erring driver to do, not what a perfect driver would. The speeds are the
        optimiser's own (its smoothed model); positions follow by Eq. 1. The speed band is the
        scenarios' spread (:func:`speed_band`).
        """
        M, dt = result.controls_mps2.size, self.step_s
        planned = result.speeds_mps[:scenarios.size]
        speeds = np.concatenate(([obs.speed_mps], scenarios.weights @ planned))
        positions = obs.position_m + dt * np.concatenate(([0.0], np.cumsum(speeds[:-1])))
        low, high = speed_band(planned, scenarios.weights, speeds[1:])
        advised, controls = None, result.controls_mps2.copy()
        if self.tracking:  # the markers, one per step from now on, the first as the (capped) advice has it
            d = self._delay_steps(obs.response)
            markers = np.concatenate(([self.marker_for(advice_mps2, obs.speed_mps)], result.controls_mps2[d + 1:]))
            advised = np.concatenate((markers, np.full(M + 1 - markers.size, markers[-1])))
            # the plan's controls are the nominal tracker's commands on the expected speeds
            controls[d:] = [self.command_for(m, v) for m, v in zip(markers, speeds)]
        elif obs.response is not None:  # the speeds the advice asks for, which the car lags (docs/design.md §11.5)
            acted = result.controls_mps2[self._delay_steps(obs.response):]
            acting = np.concatenate((acted, np.full(M - acted.size, acted[-1])))
            advised, v = [obs.speed_mps], obs.speed_mps
            for u in acting:
                v = vehicle_step(0.0, v, float(np.clip(u, self.vehicle.u_min_mps2, self.vehicle.u_max_mps2)), dt,
                                 self.vehicle)[1]
                advised.append(v)
            advised = np.array(advised)
        return Plan(obs.time_s + dt * np.arange(M + 1), positions, speeds, controls,
                    np.concatenate(([obs.speed_mps], low)), np.concatenate(([obs.speed_mps], high)), advised)


def speed_band(speeds_mps: np.ndarray, weights: np.ndarray, expected_mps: np.ndarray,
               quantiles: tuple[float, float] = BAND_QUANTILES) -> tuple[np.ndarray, np.ndarray]:
    """The spread of the scenarios' planned speeds after each step (docs/design.md §11.5).

    Parameters
    ----------
    speeds_mps : array (K, M)
        Every scenario's planned speeds.
    weights : array (K,)
        The scenarios' probabilities.
    expected_mps : array (M,)
        The probability-weighted speeds, which the band is widened to hold.
    quantiles : (float, float)
        Probabilities of the lower and upper quantile.

    Returns
    -------
    (low, high) : arrays (M,)
        Per step, the probability-weighted quantiles (the inverse of the scenarios'
        weighted distribution function: the least speed whose cumulative weight reaches the
        probability), widened where needed so that ``low <= expected_mps <= high``. One
        scenario gives its own speeds for both.
    """
    speeds_mps, weights = np.atleast_2d(speeds_mps), np.asarray(weights, dtype=float)
    low, high = np.quantile(speeds_mps, quantiles, axis=0, weights=weights, method="inverted_cdf")
    return np.minimum(low, expected_mps), np.maximum(high, expected_mps)
