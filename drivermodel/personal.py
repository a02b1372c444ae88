"""One participant's driver model, learnt across a session's blocks (docs/design.md §11.2-§11.4).

The session starts with the population's model: the paper's bins and chain, and the
error measured against the advice of the same step (Eq. 5). From the first step it also
identifies the person's response (delay, lag, gain; :mod:`drivermodel.response`) and
models the residual left by it. At the end of the practice block it fits the person's
bins to those residuals (:mod:`drivermodel.personal_bins`), carries the population's
chain onto them as the prior, and counts the practice's transitions. From then on a gate
(:mod:`drivermodel.gate`) compares the two models' prequential predictions of the applied
control and hands the controller the personal model only while it predicts better, and
only in a block whose fuel count it won (the closed-loop mpg the participant's own
tracking of the marker predicts under each model, ``study.lab.fuel_count``;
:meth:`record_fuel_count`): the gate's two counts (docs/design.md §11.9).

``personal=False`` is the "legacy" advice's model, today's behaviour: population bins,
error = applied - advised, no response and no gate; the chain is still estimated online.
"""

from dataclasses import dataclass, replace

import numpy as np

from drivermodel.bins import ErrorBins
from drivermodel.chain import MarkovChain
from drivermodel.estimation import DirichletPrior, TransitionEstimator
from drivermodel.gate import PERSONAL, POPULATION, PersonalisationGate
from drivermodel.personal_bins import carry_chain, fit_personal_bins, saturated_share
from drivermodel.response import ResponseIdentifier, ResponseModel, ResponsePredictor, residuals
from sim.messages import DriverResponse


@dataclass(frozen=True)
class StepReading:
    """What one step told the model, and what each model had predicted for it.

    Attributes
    ----------
    error_mps2 : float
        u^f - u, the paper's error (against the advice of the same step).
    residual_mps2 : float
        omega = u^f - g x(k) under the response identified before this step (the error
        itself in legacy mode).
    bin : int
        The residual's bin in the bins in use.
    saturated : bool
        The residual lies outside ``[W_first, W_last]``.
    population_prediction_mps2, personal_prediction_mps2 : float
        Each model's prediction of u^f, made before this step was used (equal in legacy mode).
    switched : str or None
        ``"personal"`` or ``"population"`` when the gate switched at this step.
    """

    error_mps2: float
    residual_mps2: float
    bin: int
    saturated: bool
    population_prediction_mps2: float
    personal_prediction_mps2: float
    switched: str | None


@dataclass(frozen=True, eq=False)
class PlanningModel:
    """What the controller should plan with: bins, their chain, and the driver's response.

    ``driver_response`` None plans as today (``u^f = u + omega``); ``last_residual_mps2``
    is the last step's omega, to be read in ``bins`` (None at a run's start).
    """

    bins: ErrorBins
    transition: np.ndarray
    driver_response: DriverResponse | None
    last_residual_mps2: float | None


def _expected_next(transition: np.ndarray, bins: ErrorBins, previous: int | None) -> float:
    """E[omega(k) | bin of omega(k-1)]; the stationary mean at a run's start."""
    row = MarkovChain(transition).stationary() if previous is None else transition[previous]
    return float(row @ bins.values_mps2)


class PersonalDriverModel:
    """The session's learner of one participant.

    Parameters
    ----------
    population_bins : ErrorBins
        The population's bins W (e.g. the paper's, Eq. 5).
    population_transition : array (n, n)
        The population's chain Q on them: the prior of every estimate.
    prior_strength : float
        Pseudo-observations per row of that prior.
    step_s : float
        The control step.
    personal : bool
        False: the legacy model (see the module docstring).
    population_name : str
        How ``bins_source`` names the population's bins.
    saturation : float
        Share of the practice residuals the personal bins may leave outside.
    forgetting : float
        lambda of the chain estimators (:class:`TransitionEstimator`).
    max_delay_steps : int
        Longest delay the response identifier considers.
    gate : PersonalisationGate or None
        The default gate when None.
    """

    def __init__(self, population_bins: ErrorBins, population_transition, prior_strength: float = 10.0,
                 step_s: float = 0.5, personal: bool = True, population_name: str = "population",
                 saturation: float = 0.05, forgetting: float = 1.0, max_delay_steps: int = 4,
                 gate: PersonalisationGate | None = None):
        q = MarkovChain(np.asarray(population_transition, dtype=float)).transition
        self._population_bins, self._population_q = population_bins, q
        self.prior_strength, self.step_s, self.personal = float(prior_strength), float(step_s), bool(personal)
        self.saturation, self.forgetting = saturation, forgetting
        prior = DirichletPrior.from_matrix(q, self.prior_strength, "population")
        self._population = TransitionEstimator(prior, forgetting)
        self._residual = TransitionEstimator(prior, forgetting) if self.personal else self._population
        self._bins = population_bins
        self._identifier = ResponseIdentifier(step_s, max_delay_steps)
        self._closed_loop: ResponseModel | None = None
        self._tracking: ResponseModel | None = None
        self._predictor = ResponsePredictor(max_delay_steps)
        self._gate = gate if gate is not None else PersonalisationGate()
        self._fuel_won: bool | None = None
        self._practice: list[tuple[list, list]] = [([], [])]
        self._in_practice = self.personal
        self._previous_error_bin: int | None = None
        self._previous_residual_bin: int | None = None
        self._last_residual: float | None = None
        self._steps = 0
        self._events: list[dict] = []
        self._bins_source = f"population:{population_name}"

    def observe(self, advised_mps2: float, applied_mps2: float, identify: bool = True) -> StepReading:
        """One control step: predict it with both models, then learn from it.

        ``identify=False`` holds the response model (the chain and the gate still learn).
        The session passes it while the personalised SMPC plans through that response: the
        advice then depends on the identified model, and identifying from it is closed-loop
        identification, which drifts. A lower gain makes the plan ask for more, which a
        participant who tracks the drawn speed does not apply, which lowers the gain further:
        in a smoke run the gain ran down to its floor of 0.2 within a block (docs/design.md
        §11.3). The response is identified in the blocks whose advice ignores it.
        """
        advised, applied = float(advised_mps2), float(applied_mps2)
        error = applied - advised
        population_prediction = advised + _expected_next(self._population.transition, self._population_bins,
                                                         self._previous_error_bin)
        error_bin = int(self._population_bins.bin_of(error))
        if not self.personal:
            self._population.update(error_bin)
            self._previous_error_bin, self._last_residual = error_bin, error
            self._steps += 1
            return StepReading(error, error, error_bin, bool(self._population_bins.out_of_range(error)),
                               population_prediction, population_prediction, None)
        response = self._predictor.advance(advised, self.planned_response)
        personal_prediction = response + _expected_next(self._residual.transition, self._bins,
                                                        self._previous_residual_bin)
        residual = applied - response
        residual_bin = int(self._bins.bin_of(residual))
        if identify:
            self._identifier.update(advised, applied)
        self._population.update(error_bin)
        self._residual.update(residual_bin)
        self._previous_error_bin, self._previous_residual_bin, self._last_residual = error_bin, residual_bin, residual
        # the gate scores the responses alone: the chain's one-step term carries the last error on
        # and so rescues any response (a gain at its floor predicted as well as the advice itself,
        # and then planned with nonsense), while the plan rests on the response over its horizon
        switched = self._gate.update(applied, advised, response, may_switch=not self._in_practice)
        if switched is not None:
            population_mse, personal_mse = self._gate.scores()
            self._events.append({"step": self._steps, "model": switched, "population_mse": population_mse,
                                 "personal_mse": personal_mse})
        if self._in_practice:
            self._practice[-1][0].append(advised)
            self._practice[-1][1].append(applied)
        self._steps += 1
        return StepReading(error, residual, residual_bin, bool(self._bins.out_of_range(residual)),
                           population_prediction, personal_prediction, switched)

    def end_run(self) -> None:
        """The run (block) ended: no transition and no response state carries into the next."""
        self._population.end_run()
        self._residual.end_run()
        self._identifier.end_run()
        self._predictor.end_run()
        self._previous_error_bin = self._previous_residual_bin = self._last_residual = None
        if self._in_practice and self._practice[-1][0]:
            self._practice.append(([], []))

    def end_practice(self) -> None:
        """Fit the person's bins and restart their chain on them (docs/design.md §11.2).

        The practice's residuals are recomputed under the response identified by its end;
        the bins are fitted to them, the population's chain is carried onto the bins as the
        prior, and the practice's transitions are counted (within its runs). Without
        practice steps (or in legacy mode) the population's bins stay.
        """
        self.end_run()
        if not self._in_practice:
            return
        self._in_practice = False
        runs = [(np.array(u), np.array(y)) for u, y in self._practice if u]
        self._practice = []
        if not runs:
            return
        model = self.planned_response
        runs_residuals = [residuals(u, y, model) for u, y in runs]
        pooled = np.concatenate(runs_residuals)
        bins = fit_personal_bins(pooled, k=self._population_bins.size, saturation=self.saturation)
        carried = carry_chain(self._population_q, self._population_bins, bins)
        self._residual = TransitionEstimator(DirichletPrior.from_matrix(carried, self.prior_strength,
                                                                        "population carried"), self.forgetting)
        for run in runs_residuals:
            for b in bins.bin_of(run):
                self._residual.update(int(b))
            self._residual.end_run()
        self._bins = bins
        self._bins_source = (f"practice: {pooled.size} steps, "
                             f"{100.0 * saturated_share(pooled, bins):.1f}% saturated at fit")

    def planning(self) -> PlanningModel | None:
        """What the personalised controller should plan with now; None while the gate says population.

        Legacy mode: always the population bins with the current Q-hat and no response.
        """
        if not self.personal:
            return PlanningModel(self._population_bins, self._population.transition, None, self._last_residual)
        if self.active != PERSONAL:
            return None
        return self.personal_model()

    def personal_model(self) -> PlanningModel:
        """The participant's own model as it stands, whatever the gate says (what the fuel count
        drives with; :meth:`planning` hands it to the controller once both counts say so)."""
        lagged = self._predictor.lagged_mps2
        return PlanningModel(self._bins, self._residual.transition,
                             self.planned_response.response(0.0 if lagged is None else lagged), self._last_residual)

    @property
    def bins(self) -> ErrorBins:
        """The bins in use: the population's until :meth:`end_practice`, then the person's."""
        return self._bins

    @property
    def transition(self) -> np.ndarray:
        """Q-hat on :attr:`bins` (of the residual; of the error in legacy mode)."""
        return self._residual.transition

    @property
    def counts(self) -> np.ndarray:
        """The transitions counted on :attr:`bins` (a copy), whose posterior mean is :attr:`transition`."""
        return self._residual.counts.copy()

    @property
    def planned_response(self) -> ResponseModel:
        """The response the personalised SMPC plans through: the identified delay and lag, gain 1.

        The gain is identified (:attr:`response_model`) but not planned with. A HUD
        participant tracks the drawn speed, so whatever their response to the advised
        acceleration's changes, a lasting offset from the drawn speed is corrected: their
        gain on speed is 1. The gain identified on the acceleration comes out low (the
        participant filters the advice's step-to-step changes, which is the lag's part), and
        a plan through it asks for ever more: with the gain at its floor of 0.2 the advice
        reached +-10 m/s^2 and a pedal participant's personalised block fell from 54 to 33
        mpg (docs/design.md §11.3).
        """
        identified = self.response_model
        return replace(identified, gain=1.0, gain_sd=0.0)

    @property
    def response_model(self) -> ResponseModel:
        """The identified response: identified in closed loop when a block gave one
        (:meth:`identified_in_closed_loop`), else online; the identity in legacy mode."""
        if not self.personal:
            return ResponseModel.identity(self.step_s)
        return self._closed_loop if self._closed_loop is not None else self._identifier.model

    def identified_in_closed_loop(self, model: ResponseModel | None) -> None:
        """Plan with ``model``, the participant's tracking of the marker identified with a known
        excitation (``drivermodel.tracking``; docs/design.md §11.8), in place of the online
        estimate; ``None`` (too few samples) keeps what there is. Its delay and lag are
        planned with, at gain 1 as every response is (:attr:`planned_response`): the gain on
        the marker is recorded, and planning with it is not yet measured."""
        if model is not None and self.personal:
            self._closed_loop = self._tracking = model

    def identified_tracking(self, model: ResponseModel | None) -> None:
        """Keep ``model``, the participant's tracking of the marker identified in closed loop, for the
        gate's fuel count (:attr:`tracking_model`) without planning through it (the followable
        advice plans through the response to the advised acceleration); ``None`` keeps what there is."""
        if model is not None and self.personal:
            self._tracking = model

    @property
    def tracking_model(self) -> ResponseModel | None:
        """The participant's tracking of the drawn marker, identified in closed loop (None before any)."""
        return self._tracking

    @property
    def last_residual_mps2(self) -> float | None:
        """The last step's residual (error in legacy mode); None at a run's start."""
        return self._last_residual

    def record_fuel_count(self, won: bool | None) -> None:
        """The fuel count of the block about to start (docs/design.md §11.9): ``True`` if
        planning through the personal model was predicted more mpg in closed loop than the
        population's, ``False`` if not (the population's plans the block, whatever the
        held-out count says), ``None`` when not counted (the held-out count alone decides)."""
        self._fuel_won = won

    @property
    def active(self) -> str:
        """``"population"`` or ``"personal"``: the model the gate chose, personal only while it
        wins both counts (held-out prediction, and the block's fuel count when counted)."""
        if not self.personal or self._gate.active != PERSONAL or self._fuel_won is False:
            return POPULATION
        return PERSONAL

    @property
    def events(self) -> list[dict]:
        """The gate's switches: ``{step, model, population_mse, personal_mse}`` (steps counted over the session)."""
        return list(self._events)

    @property
    def bins_source(self) -> str:
        """Where :attr:`bins` came from, e.g. ``practice: 240 steps, 4.6% saturated at fit``."""
        return self._bins_source
