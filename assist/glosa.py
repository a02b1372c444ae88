"""GLOSA: a rule-based Green Light Optimal Speed Advisory, the non-optimising baseline.

It tracks the Eq. 4 target speed with bounded acceleration, keeps a safe gap to the
vehicle ahead, and stops at a stop line it is not going to cross on green. The
advised control compensates drag and rolling resistance, so that the driver who
follows it exactly gets the intended net acceleration (Eq. 1).
"""

import math
from dataclasses import dataclass

from assist.target import TargetSpeedConfig, target_speed
from sim.messages import Advice, Observation
from sim.params import VehicleParams
from sim.validation import require_non_negative, require_positive
from sim.vehicle import resistance_mps2

STANDING_MPS = 0.1


@dataclass(frozen=True)
class GlosaConfig:
    """Gains and margins of the GLOSA rules (this project's choices).

    Attributes
    ----------
    gain_per_s : float
        Net acceleration per m/s of speed below the target.
    accel_mps2, decel_mps2 : float
        Comfortable net acceleration and deceleration; braking for a stop line or a
        vehicle ahead plans with ``decel_mps2``, leaving the rest of u_min as reserve
        for driver error.
    lead_decel_mps2 : float
        Hardest braking assumed of the vehicle ahead.
    standstill_gap_m, time_headway_s : float
        Desired bumper-to-bumper gap ``standstill_gap_m + time_headway_s * v``.
    gap_gain_per_s2, closing_gain_per_s : float
        Gains of the gap and closing-speed terms of car following.
    stop_margin_m : float
        Stop this far before the stop line.
    commit_buffer_s : float
        Approaching a line that is red now, the vehicle stops braking for it only once, at
        its current speed, it would arrive at least this long after the green opens.
    hold_brake_mps2 : float
        Brake held while standing (so that pedal error does not creep the car over the line).
    reaction_s : float
        The driver's reaction time assumed by the safe speed behind a vehicle ahead (Gipps'
        tau): the follower covers ``w * reaction_s`` at its new speed w before its braking
        starts. 0 plans for a driver who brakes on the next step; a late-reacting driver
        needs about its delay plus its lag.
    """

    gain_per_s: float = 0.6
    accel_mps2: float = 1.2
    decel_mps2: float = 2.0
    lead_decel_mps2: float = 3.0
    standstill_gap_m: float = 3.0
    time_headway_s: float = 1.5
    gap_gain_per_s2: float = 0.1
    closing_gain_per_s: float = 0.5
    stop_margin_m: float = 2.0
    commit_buffer_s: float = 0.5
    hold_brake_mps2: float = 1.5
    reaction_s: float = 0.0

    def __post_init__(self):
        require_positive(self, "gain_per_s", "accel_mps2", "decel_mps2", "lead_decel_mps2", "hold_brake_mps2")
        require_non_negative(self, "standstill_gap_m", "time_headway_s", "gap_gain_per_s2", "closing_gain_per_s",
                             "stop_margin_m", "commit_buffer_s", "reaction_s")


def stopping_speed_mps(room_m: float, decel_mps2: float, step_s: float, reaction_s: float = 0.0) -> float:
    """Highest speed w from which a driver who reacts ``reaction_s`` late stops within ``room_m``.

    Under ``s' = s + dt v`` braking from speed w at ``decel_mps2`` covers about
    ``w^2/(2b) + w dt/2``; the reaction adds ``w * reaction_s`` (Gipps' safe speed).
    """
    if room_m <= 0.0:
        return 0.0
    lead_in = decel_mps2 * (step_s / 2.0 + reaction_s)
    return -lead_in + math.sqrt(lead_in * lead_in + 2.0 * decel_mps2 * room_m)


class GlosaController:
    """Rule-based speed advisory for one vehicle.

    Parameters
    ----------
    vehicle : VehicleParams
    config : GlosaConfig
    target : TargetSpeedConfig
    """

    def __init__(self, vehicle: VehicleParams, config: GlosaConfig = GlosaConfig(),
                 target: TargetSpeedConfig = TargetSpeedConfig()):
        self.vehicle = vehicle
        self.config = config
        self.target_config = target

    def advise(self, obs: Observation) -> Advice:
        c, vp, dt, v = self.config, self.vehicle, obs.step_s, obs.speed_mps
        if obs.spat is None:
            target, must_stop, distance = vp.v_max_mps, False, math.inf
        else:
            distance = obs.spat.stop_line_m - obs.position_m
            aim = target_speed(distance, v, obs.spat.green_windows(), vp.v_min_mps, vp.v_max_mps, self.target_config)
            target = aim.speed_mps
            must_stop = not aim.crosses_now and (
                aim.window is None or v <= 0.0 or distance / v < aim.window.opens_s + c.commit_buffer_s)
        accel = min(max(c.gain_per_s * (target - v), -c.decel_mps2), c.accel_mps2)
        if must_stop:
            room = distance - c.stop_margin_m - v * dt
            accel = min(accel, (stopping_speed_mps(room, c.decel_mps2, dt) - v) / dt)
        if obs.predecessor is not None:
            accel = min(accel, self._following_accel(obs))
        if v < STANDING_MPS and accel <= 0.0:
            control = -c.hold_brake_mps2
        else:
            control = accel + resistance_mps2(v, vp)
        control = min(max(control, vp.u_min_mps2), vp.u_max_mps2)
        return Advice(control_mps2=control, target_speed_mps=target)

    def following_cap_mps2(self, obs: Observation, safe_only: bool = False) -> float:
        """The largest control that keeps a safe gap to the vehicle ahead (car following only).

        Used as a safety layer over other controllers' advice: a 1.5 s time gap capped by a
        Gipps-style safe speed leaves room for a driver who reacts late. ``safe_only``
        leaves the time gap's car following out: the backstop behind a plan that keeps a
        time gap itself (docs/design.md §8.1).
        """
        v = obs.speed_mps
        accel = self._safe_accel(obs) if safe_only else self._following_accel(obs)
        if v < STANDING_MPS and accel <= 0.0:
            return -self.config.hold_brake_mps2
        return min(max(accel + resistance_mps2(v, self.vehicle), self.vehicle.u_min_mps2), self.vehicle.u_max_mps2)

    def _following_accel(self, obs: Observation) -> float:
        """Car following: a desired time gap, capped by a Gipps-style safe speed."""
        c, v = self.config, obs.speed_mps
        lead = obs.predecessor
        gap = lead.position_m - obs.position_m - self.vehicle.length_m
        desired = c.standstill_gap_m + c.time_headway_s * v
        comfort = c.gap_gain_per_s2 * (gap - desired) + c.closing_gain_per_s * (lead.speed_mps - v)
        return min(comfort, self._safe_accel(obs))

    def _safe_accel(self, obs: Observation) -> float:
        """The Gipps-style safe speed's acceleration: the car can still stop behind a lead that brakes
        at ``lead_decel_mps2``, after reacting ``reaction_s`` late."""
        c, dt, v = self.config, obs.step_s, obs.speed_mps
        lead = obs.predecessor
        gap = lead.position_m - obs.position_m - self.vehicle.length_m
        room = gap + dt * (lead.speed_mps - v) - c.standstill_gap_m + lead.speed_mps ** 2 / (2.0 * c.lead_decel_mps2)
        return (stopping_speed_mps(room, c.decel_mps2, dt, c.reaction_s) - v) / dt
