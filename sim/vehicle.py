"""Longitudinal vehicle dynamics, Eq. 1, integrated by forward Euler."""

from sim.backend import EXACT, ModelOps
from sim.params import VehicleParams


def net_acceleration(speed_mps, applied_mps2, vehicle: VehicleParams):
    """Acceleration dv/dt = u^f - k_d v^2 - mu g - g theta of Eq. 1, in m/s^2."""
    return applied_mps2 - vehicle.drag_per_mass * speed_mps * speed_mps - vehicle.rolling_mps2 - vehicle.grade_mps2


def speed_after_holding_mps(speed_mps: float, control_mps2: float, horizon_s: float, vehicle: VehicleParams) -> float:
    """The speed after holding ``control_mps2`` for ``horizon_s`` from ``speed_mps`` (one Euler step of
    Eq. 1 over the whole horizon), >= 0."""
    return max(speed_mps + horizon_s * (control_mps2 - resistance_mps2(speed_mps, vehicle)), 0.0)


def resistance_mps2(speed_mps, vehicle: VehicleParams):
    """Deceleration from drag, rolling resistance and grade at this speed, in m/s^2.

    A control ``u = a + resistance_mps2(v)`` gives net acceleration ``a`` (Eq. 1).
    """
    return vehicle.drag_per_mass * speed_mps * speed_mps + vehicle.rolling_mps2 + vehicle.grade_mps2


def step(position_m, speed_mps, applied_mps2, step_s: float, vehicle: VehicleParams, ops: ModelOps = EXACT):
    """One forward-Euler step of Eq. 1.

    ``s' = s + dt v`` and ``v' = max(0, v + dt (u^f - k_d v^2 - mu g - g theta))``:
    the speed never goes below zero, since a car does not reverse. ``applied_mps2`` is
    the applied control u^f, already clipped to the vehicle's bounds.

    Returns
    -------
    (position_m, speed_mps) after the step.
    """
    speed_next = ops.floor_zero(speed_mps + step_s * net_acceleration(speed_mps, applied_mps2, vehicle))
    return position_m + step_s * speed_mps, speed_next


def clip_control(applied_mps2: float, vehicle: VehicleParams) -> float:
    """Clip an applied control to ``[u_min, u_max]``; the pedal cannot give more."""
    return min(max(applied_mps2, vehicle.u_min_mps2), vehicle.u_max_mps2)
