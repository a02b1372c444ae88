"""The session's learner in one block: what each closed step tells it, and what the planner gets.

One :class:`drivermodel.personal.PersonalDriverModel` learns the participant through the
whole session (docs/design.md §11.2-§11.4). In a block, :class:`BlockLearning` gives it
every closed step (the advice acted on and the mean applied control), records the gate's
switches as ``personal_model`` events, and says what the personalised SMPC plans with:
the learner's :class:`~drivermodel.personal.PlanningModel` (its bins, chain and the
driver's response, with the residual as the last error) while the gate says personal
(always, on the population's bins, for the legacy model), or the block's configured
population model with the raw error while it says population.
"""

import math

import numpy as np

from drivermodel.personal import PersonalDriverModel, PlanningModel, StepReading
from sim.messages import DriverResponse


class BlockLearning:
    """The learner's part in one block.

    Parameters
    ----------
    learner : PersonalDriverModel
        The session's learner (carried across blocks; told ``end_run`` before this one).
    recorder : RunRecorder
        Where the gate's switches are logged.
    personalised : bool
        The block's SMPC plans with the learner's model (condition ``personalised``).
    """

    def __init__(self, learner: PersonalDriverModel, recorder, personalised: bool):
        self.learner, self.recorder, self.personalised = learner, recorder, personalised
        self.readings: list[StepReading] = []
        self.switches: list[dict] = []
        self.given: list[float] = []  # the advice of each step of the block, in order
        self.last_error_mps2: float | None = None
        self.fuel_count: dict | None = None  # the block's fuel count (study.lab.fuel_count), if counted

    def close_step(self, time_s: float, step: int, advised_mps2: float, applied_mps2: float) -> StepReading:
        """Give the learner a closed step; a gate switch is logged as a ``personal_model`` event."""
        reading = self.learner.observe(advised_mps2, applied_mps2, identify=not self.personalised)
        self.readings.append(reading)
        self.last_error_mps2 = reading.error_mps2
        if reading.switched is not None:
            scores = self.learner.events[-1]
            switch = {"onset_s": time_s, "step": step, "model": reading.switched,
                      "population_mse": _finite(scores["population_mse"]),
                      "personal_mse": _finite(scores["personal_mse"])}
            self.switches.append(switch)
            self.recorder.event(time_s, "personal_model",
                                f"{reading.switched} (population_mse {scores['population_mse']:.4g}, "
                                f"personal_mse {scores['personal_mse']:.4g} (m/s²)² over the gate's window)")
        return reading

    def advice_given(self, control_mps2: float) -> None:
        """The advice u(k) the step that begins now shows."""
        self.given.append(float(control_mps2))

    def request(self) -> tuple[PlanningModel | None, DriverResponse | None, float | None]:
        """What to plan the next step with: (model, response, last error) for the planner.

        ``model`` is ``None`` for the block's configured model (and the raw error u^f - u
        of the last closed step); otherwise the learner's, with its response (``None`` for
        the legacy model) and the last residual. The response's lagged advice is run one
        step on, through the advice of the step now under way, since the plan is for the
        step after it (``DriverResponse.lagged_mps2`` is x before the observation's step).
        """
        model = self.learner.planning() if self.personalised else None
        if model is None:
            return None, None, self.last_error_mps2
        response = model.driver_response
        if response is not None and self.given:
            a, d = response.lag_factor, response.delay_steps
            before = response.lagged_mps2 if self.readings else self.given[0]  # x starts at the run's first advice
            acted_on = self.given[max(len(self.given) - 1 - d, 0)]
            response = DriverResponse(response.delay_steps, a, response.gain, a * before + (1.0 - a) * acted_on)
        return model, response, model.last_residual_mps2

    def identified_tracking(self, model, plan_with: bool) -> None:
        """The block's tracking of the marker, identified in closed loop (``None``: too few samples): for
        the learner to plan with (``plan_with``, the planned advice:
        :meth:`PersonalDriverModel.identified_in_closed_loop`), or for the gate's fuel count alone
        (:meth:`PersonalDriverModel.identified_tracking`)."""
        if plan_with:
            self.learner.identified_in_closed_loop(model)
        else:
            self.learner.identified_tracking(model)

    def sidecar(self) -> dict:
        """The block's learning for its sidecar (docs/design.md §11.2-§11.4)."""
        learner = self.learner
        saturated = [r.saturated for r in self.readings]
        return {"response_model": learner.response_model.to_json(),
                "planned_response": learner.planned_response.to_json() if learner.personal else None,
                "tracking_model": None if learner.tracking_model is None else learner.tracking_model.to_json(),
                "bins_source": learner.bins_source,
                "bins_mps2": learner.bins.values_mps2.tolist(),
                "saturated_share": float(np.mean(saturated)) if saturated else None,
                "driver_model_at_end": learner.active, "personal_model_events": list(self.switches),
                "fuel_count": self.fuel_count}

    def bins_seen(self) -> np.ndarray:
        """The bins of the block's steps, in the learner's bins in use (residuals; errors in legacy)."""
        return np.array([r.bin for r in self.readings], dtype=np.int64)


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None
