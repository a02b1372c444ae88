"""Driving without advice: a driver's own car following and stopping at lights.

The ``none`` controller of headless studies, the control condition against which every
advice is judged (docs/design.md §3.11). It is Treiber's Intelligent Driver Model
(Treiber, Hennecke & Helbing 2000, Phys. Rev. E 62:1805) towards the road's limit, with
the car ahead and the stop line of a light the driver stops for as obstacles:

``a = a_max [1 - (v/v0)^delta - (s*(v, dv)/s)^2]``,
``s* = s0 + max(0, v T + v dv / (2 sqrt(a_max b)))``,

where s is the gap to the obstacle and dv the closing speed (a stop line stands still,
so dv = v). The driver has no SPaT: they see the light's lamp. A red within
``sight_m`` is a standing obstacle at its stop line, and so is an amber (the last
``amber_s`` of a green, a lamp the paper's two-phase lights do not model), unless
stopping for it would take more than ``stop_decel_mps2``: then the driver goes on
through it, as at a real amber. The defaults are Treiber's city values and an amber of
4 s, the ITE interval ``1 s + v / (2 * 3.05 m/s^2)`` at 20 m/s.

The scenario's driver errors are added to this control like to any advice.
"""

import math
from dataclasses import dataclass

from sim.lights import Phase
from sim.messages import Advice, Observation
from sim.metrics import STOPPED_MPS
from sim.params import VehicleParams
from sim.validation import require, require_non_negative, require_positive
from sim.vehicle import resistance_mps2

MIN_GAP_M = 0.1
"""The smallest gap the model divides by (a touching obstacle)."""


@dataclass(frozen=True)
class FreeDrivingConfig:
    """The Intelligent Driver Model's parameters and the driver's reading of a light.

    Attributes
    ----------
    desired_speed_mps : float
        v0; 0 means the road's limit ``v_max_mps``.
    accel_mps2, decel_mps2 : float
        a_max and the comfortable deceleration b.
    time_gap_s, standstill_gap_m : float
        T and s0.
    exponent : float
        delta.
    sight_m : float
        A light farther than this is not yet seen.
    amber_s : float
        The last seconds of a green that its lamp shows amber.
    stop_decel_mps2 : float
        The hardest constant braking a driver accepts to stop at an amber.
    hold_brake_mps2 : float
        Brake held while standing.
    """

    desired_speed_mps: float = 0.0
    accel_mps2: float = 1.0
    decel_mps2: float = 1.5
    time_gap_s: float = 1.5
    standstill_gap_m: float = 2.0
    exponent: float = 4.0
    sight_m: float = 300.0
    amber_s: float = 4.0
    stop_decel_mps2: float = 3.0
    hold_brake_mps2: float = 1.5

    def __post_init__(self):
        require_positive(self, "accel_mps2", "decel_mps2", "exponent", "stop_decel_mps2", "hold_brake_mps2")
        require_non_negative(self, "desired_speed_mps", "time_gap_s", "standstill_gap_m", "sight_m", "amber_s")
        for name in ("desired_speed_mps", "accel_mps2", "decel_mps2", "time_gap_s", "standstill_gap_m", "exponent",
                     "sight_m", "amber_s", "stop_decel_mps2", "hold_brake_mps2"):
            require(math.isfinite(getattr(self, name)) and getattr(self, name) <= 1e6, name,
                    "a finite number of at most 1e6", getattr(self, name))


def idm_acceleration_mps2(speed_mps: float, desired_mps: float, gap_m: float, closing_mps: float,
                          config: FreeDrivingConfig) -> float:
    """The IDM's net acceleration towards ``desired_mps`` (> 0) behind an obstacle ``gap_m`` ahead
    closing at ``closing_mps`` (``gap_m`` inf: none)."""
    c = config
    free = 1.0 - (speed_mps / desired_mps) ** c.exponent
    if math.isinf(gap_m):
        return c.accel_mps2 * free
    wanted = c.standstill_gap_m + max(0.0, speed_mps * c.time_gap_s
                                      + speed_mps * closing_mps / (2.0 * math.sqrt(c.accel_mps2 * c.decel_mps2)))
    return c.accel_mps2 * (free - (wanted / max(gap_m, MIN_GAP_M)) ** 2)


class FreeDriver:
    """One vehicle driven without advice, as a :class:`sim.protocols.Controller`.

    Parameters
    ----------
    vehicle : VehicleParams
    config : FreeDrivingConfig
    """

    def __init__(self, vehicle: VehicleParams, config: FreeDrivingConfig = FreeDrivingConfig()):
        self.vehicle = vehicle
        self.config = config
        self.desired_mps = config.desired_speed_mps or vehicle.v_max_mps
        self._going_through: int | None = None

    def advise(self, obs: Observation) -> Advice:
        c, v = self.config, obs.speed_mps
        accel = idm_acceleration_mps2(v, self.desired_mps, math.inf, 0.0, c)
        if obs.predecessor is not None:
            lead = obs.predecessor
            gap = lead.position_m - obs.position_m - self.vehicle.length_m
            accel = min(accel, idm_acceleration_mps2(v, self.desired_mps, gap, v - lead.speed_mps, c))
        if obs.spat is not None and self.stops_for_light(obs):
            distance = obs.spat.stop_line_m - obs.position_m
            accel = min(accel, idm_acceleration_mps2(v, self.desired_mps, distance, v, c))
        if v < STOPPED_MPS and accel <= 0.0:
            control = -c.hold_brake_mps2
        else:
            control = accel + resistance_mps2(v, self.vehicle)
        control = min(max(control, self.vehicle.u_min_mps2), self.vehicle.u_max_mps2)
        return Advice(control_mps2=control, target_speed_mps=self.desired_mps)

    def stops_for_light(self, obs: Observation) -> bool:
        """Whether the next light is an obstacle: a red in sight, or an amber the driver can stop for.

        Once the driver goes on through an amber, they keep going through that light.
        """
        spat, c, v = obs.spat, self.config, obs.speed_mps
        distance = spat.stop_line_m - obs.position_m
        if distance > c.sight_m or self._going_through == spat.light:
            return False
        if spat.phase is Phase.RED:
            return True
        if spat.time_to_change_s > c.amber_s:
            return False
        if distance > 0.0 and v * v / (2.0 * distance) <= c.stop_decel_mps2:
            return True
        self._going_through = spat.light
        return False
