"""Per-vehicle metrics of an episode (docs/design.md §3.9).

Two views of fuel economy are reported. The paper's is fixed-time: mpg over whatever
distance a vehicle covered in the episode, which depends on where it happens to be at
the end (waiting at a red light scores worse than cruising). The fixed-route view is
fuel and time to pass a given light, which is fairer between controllers.
"""

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from sim.fuel import miles_per_gallon
from sim.fuel_models import EQ2_CLASS, FUEL_MODELS, NOT_AVAILABLE, FuelScores

STOPPED_MPS = 0.1
"""Below this speed a vehicle counts as standing (idling)."""
MOVING_MPS = 1.0
"""A new stop is counted only after the vehicle has exceeded this speed again."""


@dataclass(frozen=True)
class FuelEconomy:
    """One vehicle's fuel in one episode under one fuel model (docs/design.md §3.10).

    Attributes
    ----------
    model : str
        ``eq2``, ``hbefa4`` or ``phemlight5``.
    vehicle_class : str
        The class the model scored with.
    fuel_ml, mpg :
        Over the whole episode (fixed time).
    route_fuel_ml, route_mpg :
        From the start to the route's end, or ``None`` if the vehicle never got there.
    """

    model: str
    vehicle_class: str
    fuel_ml: float
    mpg: float
    route_fuel_ml: float | None
    route_mpg: float | None


@dataclass(frozen=True)
class VehicleMetrics:
    """What one vehicle did in one episode.

    Attributes
    ----------
    id : int
        1 for the leader.
    distance_m, fuel_ml, mpg :
        Fixed-time figures: over the whole episode.
    travel_time_s :
        Time at which the vehicle passed the fixed route's end (``route_light``), or
        ``None`` if it never did.
    route_fuel_ml, route_mpg :
        Fuel and economy from the start to the route's end, or ``None``.
    idle_s :
        Time spent standing (speed below 0.1 m/s).
    stops :
        Number of times the vehicle came to a stand after moving.
    red_violations :
        Stop lines crossed while red. Must be 0.
    min_gap_m :
        Smallest bumper-to-bumper gap to the predecessor; ``None`` for the leader.
    collisions :
        Times the gap became negative. Must be 0.
    rms_tracking_error_mps2 :
        RMS of applied minus advised control.
    fallbacks :
        Steps on which the controller used its safe fallback.
    filtered_steps :
        Steps on which a safety layer lowered the advice.
    solve_ms_median, solve_ms_p95 :
        Controller solve time per step, or ``None`` for controllers that solve nothing.
    scenarios_median :
        Median number of error scenarios per solve, or ``None``.
    covered_probability_median :
        Median probability mass of the scenario tree, or ``None`` without trees.
    economy : tuple of FuelEconomy
        Fuel under each model scored, ``eq2`` first (its figures equal ``fuel_ml``,
        ``mpg``, ``route_fuel_ml`` and ``route_mpg``).
    """

    id: int
    distance_m: float
    fuel_ml: float
    mpg: float
    travel_time_s: float | None
    route_fuel_ml: float | None
    route_mpg: float | None
    idle_s: float
    stops: int
    red_violations: int
    min_gap_m: float | None
    collisions: int
    rms_tracking_error_mps2: float
    fallbacks: int
    filtered_steps: int
    solve_ms_median: float | None
    solve_ms_p95: float | None
    scenarios_median: float | None
    covered_probability_median: float | None
    economy: tuple[FuelEconomy, ...] = ()

    def by_model(self) -> dict:
        """Flat fields of every fuel model: ``mpg_<model>``, ``route_mpg_<model>``, ``fuel_ml_<model>`` and
        ``route_fuel_ml_<model>`` for each of :data:`sim.fuel_models.FUEL_MODELS`, holding
        :data:`sim.fuel_models.NOT_AVAILABLE` for a model that was not scored."""
        scored = {e.model: e for e in self.economy}
        fields = {}
        for model in FUEL_MODELS:
            e = scored.get(model)
            for name in ECONOMY_FIELDS:
                fields[f"{name}_{model}"] = NOT_AVAILABLE if e is None else getattr(e, name)
        return fields


ECONOMY_FIELDS = ("mpg", "route_mpg", "fuel_ml", "route_fuel_ml")
"""The figures of :class:`FuelEconomy` that results carry per model, as ``<figure>_<model>``."""
MODEL_COLUMNS = tuple(f"{name}_{model}" for model in FUEL_MODELS for name in ECONOMY_FIELDS)
"""Every per-model column of a summary table."""


def count_stops(speeds_mps: np.ndarray) -> int:
    """Number of standstills entered after moving, with hysteresis against jitter."""
    stops, moving = 0, False
    for v in speeds_mps:
        if v > MOVING_MPS:
            moving = True
        elif v < STOPPED_MPS and moving:
            stops += 1
            moving = False
    return stops


def count_collisions(gaps_m: np.ndarray) -> int:
    """Number of times a gap turned negative (entering an overlap)."""
    overlapping = np.asarray(gaps_m) < 0.0
    return int(np.count_nonzero(overlapping[1:] & ~overlapping[:-1]) + (1 if overlapping[:1].any() else 0))


def vehicle_metrics(vehicle: int, rows: pd.DataFrame, final_position_m: float, final_gap_m: float | None,
                    crossings: pd.DataFrame, route_end_m: float, step_s: float,
                    scores: FuelScores | None = None) -> VehicleMetrics:
    """Metrics of one vehicle from its trajectory rows and stop-line crossings.

    ``scores`` holds the vehicle's fuel per step under each model scored; without it,
    Eq. 2's ``fuel_ml`` column alone.
    """
    speed = rows["speed_mps"].to_numpy()
    start_m = float(rows["position_m"].iloc[0])
    distance = final_position_m - start_m
    if scores is None:
        scores = FuelScores({"eq2": rows["fuel_ml"].to_numpy()}, {"eq2": EQ2_CLASS})

    travel_time = None
    if start_m < route_end_m <= final_position_m:
        travel_time = _crossing_time(rows, route_end_m, final_position_m, step_s)
    economy = tuple(_economy(model, fuel, scores.vehicle_class[model], distance, route_end_m - start_m, travel_time,
                             step_s) for model, fuel in scores.step_fuel_ml.items())
    eq2 = next(e for e in economy if e.model == "eq2")

    gaps = rows["gap_m"].to_numpy()
    if final_gap_m is None:
        min_gap, collisions = None, 0
    else:
        gaps = np.append(gaps, final_gap_m)
        min_gap, collisions = float(np.min(gaps)), count_collisions(gaps)

    error = rows["applied_control_mps2"].to_numpy() - rows["advised_control_mps2"].to_numpy()
    solve = rows["solve_ms"].to_numpy()
    solve = solve[~np.isnan(solve)]
    scenarios = rows["scenarios"].to_numpy()
    scenarios = scenarios[scenarios > 0]
    coverage = rows["covered_probability"].to_numpy()
    coverage = coverage[~np.isnan(coverage)]
    return VehicleMetrics(
        id=vehicle,
        distance_m=distance,
        fuel_ml=eq2.fuel_ml,
        mpg=eq2.mpg,
        travel_time_s=travel_time,
        route_fuel_ml=eq2.route_fuel_ml,
        route_mpg=eq2.route_mpg,
        idle_s=float(np.count_nonzero(speed < STOPPED_MPS) * step_s),
        stops=count_stops(speed),
        red_violations=int((crossings["phase"] == "red").sum()),
        min_gap_m=min_gap,
        collisions=collisions,
        rms_tracking_error_mps2=float(math.sqrt(np.mean(error ** 2))),
        fallbacks=int(rows["fallback"].sum()),
        filtered_steps=int(rows["filtered"].sum()),
        solve_ms_median=float(np.median(solve)) if solve.size else None,
        solve_ms_p95=float(np.percentile(solve, 95)) if solve.size else None,
        scenarios_median=float(np.median(scenarios)) if scenarios.size else None,
        covered_probability_median=float(np.median(coverage)) if coverage.size else None,
        economy=economy,
    )


def _economy(model: str, fuel: np.ndarray, vehicle_class: str, distance_m: float, route_m: float,
             travel_time_s: float | None, step_s: float) -> FuelEconomy:
    """A model's figures from its fuel per step; the route's fuel counts the crossing step pro rata."""
    total = float(np.sum(fuel))
    route_fuel = route_mpg = None
    if travel_time_s is not None:
        k = int(travel_time_s // step_s)
        route_fuel = float(fuel[:k].sum() + fuel[k] * (travel_time_s - k * step_s) / step_s) if k < len(fuel) \
            else total
        route_mpg = miles_per_gallon(route_m, route_fuel)
    return FuelEconomy(model, vehicle_class, total, miles_per_gallon(distance_m, total), route_fuel, route_mpg)


def _crossing_time(rows: pd.DataFrame, line_m: float, final_position_m: float, step_s: float) -> float:
    """Time at which the forward-Euler trajectory crossed ``line_m`` (positions are linear in a step)."""
    pos = np.append(rows["position_m"].to_numpy(), final_position_m)
    k = int(np.argmax(pos >= line_m)) - 1
    return float(rows["time_s"].iloc[k] + (line_m - pos[k]) / (pos[k + 1] - pos[k]) * step_s)
