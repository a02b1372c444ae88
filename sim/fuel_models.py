"""The fuel models that score a driven speed trace: the paper's Eq. 2 and SUMO's.

Eq. 2 (:mod:`sim.fuel`) is the paper's model and the MPC's objective. Beside it every
result is scored by models the project did not choose (docs/design.md §3.10):

* ``hbefa4``: SUMO's 7-term fit of the HBEFA 4.2 tables, class ``HBEFA4/PC_petrol_Euro-4``;
* ``phemlight5``: SUMO's power-based PHEMlight5, class ``PHEMlight5/PC_EU4_G`` (the
  structurally independent one).

SUMO's models take the kinematic acceleration dv/dt, not Eq. 2's pedal command. A step
k of the forward-Euler dynamics (Eq. 1) accelerates at ``a(k) = (v(k+1) - v(k)) / dt``;
SUMO scores it as its own simulation reports a step, at the speed reached with the
acceleration that reached it, ``(v(k+1), a(k))`` (the convention of its
``--compute-a``, under which its NEDC reference is computed).
Fuel is converted from mass to volume at :data:`PETROL_DENSITY_G_PER_L`.
"""

from dataclasses import dataclass, field

import numpy as np

from sim.backend import EXACT
from sim.fuel import fuel_rate_mlps, miles_per_gallon
from sim.params import FuelParams, VehicleParams
from sim.sumo_emissions import check_emission_class, fuel_rates_mgps, sumo_available
from sim.validation import require
from sim.vehicle import net_acceleration

FUEL_MODELS = ("eq2", "hbefa4", "phemlight5")
"""Every fuel model by name; ``eq2`` first."""
SUMO_MODELS = ("hbefa4", "phemlight5")
"""The models computed by SUMO's own code."""
CLASS_PREFIX = {"hbefa4": "HBEFA4/", "phemlight5": "PHEMlight5/"}
"""What a SUMO emission class of each model starts with."""
PETROL_DENSITY_G_PER_L = 742.0
"""Density of petrol converting SUMO's mg to ml (EN 228 allows 720-775 g/L)."""
NOT_AVAILABLE = "not available"
"""What a result holds for a model that could not be computed (never 0)."""
SUMO_SAMPLE_S = 0.1
"""The lab's frames are scored by SUMO on samples this long (:func:`score_frames`): against every
frame at 60 Hz it changes a block's fuel by less than 0.3% and costs a sixth of the time."""
EQ2_CLASS = "eq2/paper"
"""The vehicle class recorded for Eq. 2: the scenario's own coefficients (Kamal et al.)."""


@dataclass(frozen=True)
class ScoringConfig:
    """Which fuel models score an episode's trajectory, and with which vehicle classes.

    Attributes
    ----------
    models : tuple of str
        Names among :data:`FUEL_MODELS`. Empty (the default) means ``eq2`` and every
        SUMO model that is installed; a SUMO model named here must be installed.
    hbefa4_class, phemlight5_class : str
        The SUMO emission class of each model.
    """

    models: tuple[str, ...] = ()
    hbefa4_class: str = "HBEFA4/PC_petrol_Euro-4"
    phemlight5_class: str = "PHEMlight5/PC_EU4_G"

    def __post_init__(self):
        require(all(m in FUEL_MODELS for m in self.models) and len(set(self.models)) == len(self.models),
                "models", "distinct names among " + ", ".join(FUEL_MODELS), list(self.models))
        for model in SUMO_MODELS:
            name = f"{model}_class"
            require(isinstance(getattr(self, name), str) and getattr(self, name).startswith(CLASS_PREFIX[model])
                    and len(getattr(self, name)) <= 100, name,
                    f"a SUMO emission class starting {CLASS_PREFIX[model]!r}", getattr(self, name))

    def vehicle_class(self, model: str) -> str:
        """The vehicle class model ``model`` scores with."""
        return EQ2_CLASS if model == "eq2" else getattr(self, f"{model}_class")

    def scored(self) -> tuple[str, ...]:
        """The models that will be computed: those asked for, or ``eq2`` and every installed one."""
        if self.models:
            return tuple(m for m in FUEL_MODELS if m in self.models)
        return ("eq2",) + (SUMO_MODELS if sumo_available() else ())

    def check(self) -> None:
        """Check at the edge that every model asked for can be computed.

        Raises
        ------
        sim.validation.InvalidField
            A SUMO model is named and SUMO is not installed, or SUMO does not know a class.
        """
        for model in self.scored():
            if model == "eq2":
                continue
            require(sumo_available(), "models", f"models that can be computed here ({model} needs SUMO: pip install "
                                                "'driverloop[sumo]')", list(self.models))
            try:
                check_emission_class(self.vehicle_class(model))
            except ValueError:
                require(False, f"{model}_class", "an emission class that SUMO knows", self.vehicle_class(model))


@dataclass(frozen=True)
class FuelScores:
    """The fuel of one vehicle's trace under each model scored, in ml per control step.

    Attributes
    ----------
    step_fuel_ml : dict
        Model name to one number per control step of the trace.
    vehicle_class : dict
        Model name to the vehicle class it scored with.
    """

    step_fuel_ml: dict = field(default_factory=dict)
    vehicle_class: dict = field(default_factory=dict)

    def fields(self, distance_m: float) -> dict:
        """``fuel_ml_<model>`` and ``mpg_<model>`` over ``distance_m`` for every model of
        :data:`FUEL_MODELS` (:data:`NOT_AVAILABLE` for one not scored; mpg ``None`` without fuel)."""
        out = {}
        for model in FUEL_MODELS:
            fuel = self.step_fuel_ml.get(model)
            total = None if fuel is None else float(np.sum(fuel))
            mpg = None if total is None else miles_per_gallon(distance_m, total)
            out[f"fuel_ml_{model}"] = NOT_AVAILABLE if fuel is None else total
            out[f"mpg_{model}"] = NOT_AVAILABLE if fuel is None else (mpg if np.isfinite(mpg) else None)
        return out


def kinematic_acceleration_mps2(speeds_mps: np.ndarray, applied_mps2: np.ndarray, step_s: float,
                                vehicle: VehicleParams) -> np.ndarray:
    """dv/dt over each step of a forward-Euler trace of Eq. 1: the net acceleration, floored
    so that the speed does not go below zero (a standing car braking has dv/dt = 0)."""
    speeds = np.asarray(speeds_mps, dtype=float)
    return np.maximum(net_acceleration(speeds, np.asarray(applied_mps2, dtype=float), vehicle), -speeds / step_s)


def score_trace(speeds_mps: np.ndarray, applied_mps2: np.ndarray, step_s: float, vehicle: VehicleParams,
                fuel: FuelParams, scoring: ScoringConfig) -> FuelScores:
    """The fuel of one trace, step by step, under every model ``scoring`` computes.

    ``eq2`` is Eq. 2 at each step's speed and applied control; the SUMO models are one
    call of SUMO's binary per model at each step's end speed and dv/dt, their mg/s rates
    times the step.

    Raises
    ------
    sim.sumo_emissions.SumoUnavailable
        A SUMO model is asked for and SUMO is not installed.
    """
    return score_traces([(speeds_mps, applied_mps2)], step_s, vehicle, fuel, scoring)[0]


def score_traces(traces: list, step_s: float, vehicle: VehicleParams, fuel: FuelParams,
                 scoring: ScoringConfig) -> list[FuelScores]:
    """:func:`score_trace` of several traces (``(speeds, applied)`` pairs, an episode's vehicles)
    with one call of SUMO's binary per model for all of them: its rows are scored one by one."""
    traces = [(np.asarray(v, dtype=float), np.asarray(u, dtype=float)) for v, u in traces]
    scored = scoring.scored()
    scores = [{} for _ in traces]
    if "eq2" in scored:
        for out, (speeds, applied) in zip(scores, traces):
            out["eq2"] = fuel_rate_mlps(speeds, applied, vehicle, fuel, EXACT) * step_s
    sumo = [m for m in scored if m in SUMO_MODELS]
    if sumo:
        speeds = np.concatenate([v for v, _ in traces])
        accel = np.concatenate([kinematic_acceleration_mps2(v, u, step_s, vehicle) for v, u in traces])
        ends = np.cumsum([v.size for v, _ in traces])[:-1]
        for model in sumo:
            rates = fuel_rates_mgps(speeds + accel * step_s, accel, scoring.vehicle_class(model), step_s,
                                    vehicle.grade_rad)
            for out, part in zip(scores, np.split(rates * step_s / PETROL_DENSITY_G_PER_L, ends)):
                out[model] = part
    classes = {m: scoring.vehicle_class(m) for m in scored}
    return [FuelScores({m: out[m] for m in scored}, dict(classes)) for out in scores]


def score_frames(speeds_mps: np.ndarray, applied_mps2: np.ndarray, frame_s: float, vehicle: VehicleParams,
                 fuel: FuelParams, scoring: ScoringConfig) -> FuelScores:
    """The fuel of a lab block's frames, frame by frame, under every model ``scoring`` computes.

    Eq. 2 is scored at every frame. SUMO's models are scored on samples of about
    :data:`SUMO_SAMPLE_S`, each the speed at its first frame and the mean applied control
    over its frames, and each sample's fuel is spread evenly over its frames; the last,
    shorter sample counts for its own length.
    """
    speeds = np.asarray(speeds_mps, dtype=float)
    applied = np.asarray(applied_mps2, dtype=float)
    scored = scoring.scored()
    scores, classes = {}, {}
    if "eq2" in scored:
        scores["eq2"] = fuel_rate_mlps(speeds, applied, vehicle, fuel, EXACT) * frame_s
        classes["eq2"] = EQ2_CLASS
    per = max(1, int(round(SUMO_SAMPLE_S / frame_s)))
    starts = np.arange(0, speeds.size, per)
    counts = np.diff(np.append(starts, speeds.size))
    sampled = np.add.reduceat(applied, starts) / counts if speeds.size else np.zeros(0)
    for model in (m for m in scored if m in SUMO_MODELS):
        one = ScoringConfig((model,), scoring.hbefa4_class, scoring.phemlight5_class)
        per_sample = score_trace(speeds[starts], sampled, frame_s * per, vehicle, fuel, one).step_fuel_ml[model]
        scores[model] = np.repeat(per_sample / per, counts)
        classes[model] = scoring.vehicle_class(model)
    return FuelScores(scores, classes)
