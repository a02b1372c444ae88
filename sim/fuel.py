"""Fuel-rate model, Eq. 2, and fuel economy."""

from sim.backend import EXACT, ModelOps
from sim.params import FuelParams, VehicleParams

METRES_PER_MILE = 1609.344
ML_PER_US_GALLON = 3785.41


def fuel_rate_mlps(speed_mps, applied_mps2, vehicle: VehicleParams, fuel: FuelParams, ops: ModelOps = EXACT):
    """Fuel rate of Eq. 2, in ml/s.

    ``(1 - zeta)(f_cruise + f_accel) + zeta F_d`` with
    ``f_cruise = b0 + b1 v + b2 v^2 + b3 v^3``, ``f_accel = a_hat (c0 + c1 v + c2 v^2)``,
    ``a_hat = -k_d v^2 - mu g + u^f``, and ``zeta = 1`` when ``v = 0`` or ``u^f < 0``.
    The rate is never below zero.
    """
    v = speed_mps
    a_hat = applied_mps2 - vehicle.drag_per_mass * v * v - vehicle.rolling_mps2
    cruise = fuel.b0 + v * (fuel.b1 + v * (fuel.b2 + v * fuel.b3))
    accel = a_hat * (fuel.c0 + v * (fuel.c1 + v * fuel.c2))
    zeta = ops.braking(v, applied_mps2)
    return ops.floor_zero((1.0 - zeta) * (cruise + accel) + zeta * fuel.idle_rate_mlps)


def braked_fuel_rate_mlps(speed_mps, applied_mps2, fuel: FuelParams, ops: ModelOps = EXACT):
    """The fuel Eq. 2 charged for the speed that braking throws away, in ml/s.

    Eq. 2 charges ``c0 + c1 v + c2 v^2`` ml per m/s of speed gained at speed v; braking
    with ``u^f < 0`` destroys ``-u^f`` m/s of it each second, which Eq. 2 prices at its
    idle rate alone. HBEFA4 and PHEMlight5 charge that energy where it was bought, so a
    plan that prices it, ``eq2-braked``, stops buying speed it brakes away
    (docs/design.md §3.10).
    """
    v = speed_mps
    return ops.floor_zero(-applied_mps2) * (fuel.c0 + v * (fuel.c1 + v * fuel.c2))


def miles_per_gallon(distance_m: float, fuel_ml: float) -> float:
    """Fuel economy in miles per US gallon; NaN when no fuel was used."""
    if fuel_ml <= 0.0:
        return float("nan")
    return (distance_m / METRES_PER_MILE) / (fuel_ml / ML_PER_US_GALLON)
