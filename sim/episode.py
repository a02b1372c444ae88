"""The headless episode loop: n vehicles, each with a controller and a driver.

One control step (docs/design.md §2), leader first:

1. the vehicle observes its state, the upcoming light's SPaT and its predecessor's
   latest V2V message (published earlier in the same step);
2. its controller returns advice u(k) and a plan, which it broadcasts;
3. its driver applies u^f(k) = u(k) + omega(k), clipped to the vehicle's bounds;

then every vehicle is integrated by Eq. 1 and fuel is accumulated by Eq. 2. The
measured error u^f(k) - u(k) reaches the controller at the next step. After the last
step each vehicle's trace is scored by the world's other fuel models too.
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from sim.backend import SCALAR
from sim.fuel import fuel_rate_mlps
from sim.fuel_models import score_traces
from sim.lights import Road
from sim.messages import Advice, Observation, V2VMessage
from sim.metrics import VehicleMetrics, vehicle_metrics
from sim.protocols import Controller, Driver
from sim.vehicle import clip_control, step as vehicle_step
from sim.world import WorldConfig


@dataclass(frozen=True, eq=False)
class EpisodeResult:
    """Everything one episode produced.

    Attributes
    ----------
    trajectory : pandas.DataFrame
        One row per vehicle per control step (columns in :data:`TRAJECTORY_COLUMNS`).
    lights : pandas.DataFrame
        Every light's phases over the episode: ``light``, ``position_m``, ``phase``,
        ``start_s``, ``end_s``.
    crossings : pandas.DataFrame
        Each stop-line crossing: ``vehicle``, ``light``, ``time_s``, ``phase``.
    events : pandas.DataFrame
        Controller events: ``time_s``, ``vehicle``, ``event``.
    vehicles : tuple of VehicleMetrics
        Per-vehicle metrics (docs/design.md §3.9), leader first.
    """

    seed: int
    world: WorldConfig
    trajectory: pd.DataFrame
    lights: pd.DataFrame
    crossings: pd.DataFrame
    events: pd.DataFrame
    vehicles: tuple[VehicleMetrics, ...]


TRAJECTORY_COLUMNS = (
    "time_s", "vehicle", "position_m", "speed_mps", "advised_control_mps2", "applied_control_mps2",
    "error_mps2", "driver_error_mps2", "fuel_ml", "target_speed_mps", "next_light", "light_phase",
    "gap_m", "solve_ms", "scenarios", "covered_probability", "fallback", "filtered",
)


def run_episode(world: WorldConfig, controllers: Sequence[Controller], drivers: Sequence[Driver], seed: int,
                on_step: Callable[[int], None] | None = None) -> EpisodeResult:
    """Run one headless episode.

    Parameters
    ----------
    world : WorldConfig
    controllers, drivers : sequences
        One of each per vehicle, leader first.
    seed : int
        Seeds the lights; drivers carry their own seeded streams.
    on_step : callable, optional
        Called with the step index after every step (progress bars).

    Returns
    -------
    EpisodeResult
    """
    n = world.vehicles
    if len(controllers) != n or len(drivers) != n:
        raise ValueError(f"need {n} controllers and drivers, got {len(controllers)} and {len(drivers)}")
    vp, fp, dt = world.vehicle, world.fuel, world.step_s
    road = Road(world.road, seed, world.reach_m)
    steps = world.steps

    positions = list(world.fleet.initial_positions_m)
    speeds = [world.fleet.initial_speed_mps] * n
    last_error: list[float | None] = [None] * n
    cols = {name: [] for name in TRAJECTORY_COLUMNS}
    crossings, events = [], []

    for k in range(steps):
        t = k * dt
        message: V2VMessage | None = None
        applied = [0.0] * n
        for i in range(n):
            light = road.next_light(positions[i])
            spat = light.spat(t) if light is not None else None
            obs = Observation(vehicle=i + 1, step=k, time_s=t, step_s=dt, position_m=positions[i],
                              speed_mps=speeds[i], spat=spat, predecessor=message, last_error_mps2=last_error[i])
            advice: Advice = controllers[i].advise(obs)
            intended = drivers[i].applied_control(k, advice.control_mps2, speeds[i])
            applied[i] = clip_control(intended, vp)
            last_error[i] = applied[i] - advice.control_mps2
            gap = message.position_m - positions[i] - vp.length_m if message is not None else float("nan")
            message = V2VMessage(i + 1, t, positions[i], speeds[i], advice.plan)
            for event in advice.events:
                events.append((t, i + 1, event))
            _append_row(cols, t, i + 1, positions[i], speeds[i], advice, applied[i], intended,
                        fuel_rate_mlps(speeds[i], applied[i], vp, fp, SCALAR) * dt, spat, gap)
        for i in range(n):
            before = positions[i]
            positions[i], speeds[i] = vehicle_step(before, speeds[i], applied[i], dt, vp, SCALAR)
            for light in road.lights_crossed(before, positions[i]):
                t_cross = t + (light.position_m - before) / (positions[i] - before) * dt
                crossings.append((i + 1, light.index, t_cross, str(light.phase_at(t_cross))))
        if on_step is not None:
            on_step(k)

    final_gaps = [None] + [positions[i - 1] - positions[i] - vp.length_m for i in range(1, n)]
    return episode_result(seed, world, road, pd.DataFrame(cols), crossings, events, positions, final_gaps)


def episode_result(seed: int, world: WorldConfig, road: Road, trajectory: pd.DataFrame, crossings: list,
                   events: list, final_positions_m: Sequence[float], final_gaps_m: Sequence[float | None]
                   ) -> EpisodeResult:
    """An episode's result from its trajectory rows (:data:`TRAJECTORY_COLUMNS`), stop-line
    crossings ``(vehicle, light, time_s, phase)`` and events ``(time_s, vehicle, event)``:
    every vehicle's trace scored under the world's fuel models, and its metrics.

    ``final_positions_m`` and ``final_gaps_m`` are each vehicle's after the last step (the
    leader's gap is None)."""
    n, vp, fp, dt = world.vehicles, world.vehicle, world.fuel, world.step_s
    end_s = world.steps * dt
    trajectory["light_phase"] = trajectory["light_phase"].astype("string")
    crossings_df = pd.DataFrame(crossings, columns=["vehicle", "light", "time_s", "phase"])
    lights_df = pd.DataFrame(
        [(light.index, light.position_m, str(phase), start, end)
         for light in road.lights for phase, start, end in light.schedule(end_s)],
        columns=["light", "position_m", "phase", "start_s", "end_s"])
    route_end_m = world.road.first_light_m + (world.route_light - 1) * world.road.light_spacing_m
    by_vehicle = [trajectory[trajectory["vehicle"] == i + 1] for i in range(n)]
    scores = score_traces([(rows["speed_mps"].to_numpy(), rows["applied_control_mps2"].to_numpy())
                           for rows in by_vehicle], dt, vp, fp, world.scoring)
    metrics = tuple(
        vehicle_metrics(
            vehicle=i + 1,
            rows=by_vehicle[i],
            final_position_m=final_positions_m[i],
            final_gap_m=final_gaps_m[i],
            crossings=crossings_df[crossings_df["vehicle"] == i + 1],
            route_end_m=route_end_m,
            step_s=dt,
            scores=scores[i],
        )
        for i in range(n))
    return EpisodeResult(seed, world, trajectory, lights_df, crossings_df,
                         pd.DataFrame(events, columns=["time_s", "vehicle", "event"]), metrics)


def _append_row(cols, t, vehicle, position, speed, advice: Advice, applied, intended, fuel_ml, spat, gap):
    cols["time_s"].append(t)
    cols["vehicle"].append(vehicle)
    cols["position_m"].append(position)
    cols["speed_mps"].append(speed)
    cols["advised_control_mps2"].append(advice.control_mps2)
    cols["applied_control_mps2"].append(applied)
    cols["error_mps2"].append(applied - advice.control_mps2)
    cols["driver_error_mps2"].append(intended - advice.control_mps2)
    cols["fuel_ml"].append(fuel_ml)
    cols["target_speed_mps"].append(advice.target_speed_mps)
    cols["next_light"].append(spat.light if spat is not None else 0)
    cols["light_phase"].append(str(spat.phase) if spat is not None else "none")
    cols["gap_m"].append(gap)
    cols["solve_ms"].append(np.nan if advice.solve_ms is None else advice.solve_ms)
    cols["scenarios"].append(0 if advice.scenarios is None else advice.scenarios)
    cols["covered_probability"].append(np.nan if advice.covered_probability is None else advice.covered_probability)
    cols["fallback"].append(advice.fallback)
    cols["filtered"].append(advice.filtered)

