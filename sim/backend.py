"""The backend switch under the model equations.

Eq. 1 and Eq. 2 are written once, in :mod:`sim.vehicle` and :mod:`sim.fuel`, as plain
arithmetic. Their only non-arithmetic parts are the braking/idling switch zeta of Eq. 2
and the floors at zero (a car does not reverse; a fuel rate is never negative). Those
go through an *ops* object, so the same code runs on numpy values in the simulator
(:data:`EXACT`) and on CasADi symbols in the MPC, where ``assist`` supplies smoothed
ops as a documented approximation for the optimiser only.
"""

from typing import Any, Protocol

import numpy as np


class ModelOps(Protocol):
    """The two non-arithmetic operations that Eq. 1 and Eq. 2 need."""

    def braking(self, speed_mps: Any, applied_mps2: Any) -> Any:
        """zeta of Eq. 2: 1 when standing (v = 0) or braking (u^f < 0), else 0."""

    def floor_zero(self, value: Any) -> Any:
        """max(0, value)."""


class ExactOps:
    """Exact evaluation with numpy; works on scalars and arrays alike."""

    def braking(self, speed_mps, applied_mps2):
        return np.where((np.asarray(speed_mps) <= 0.0) | (np.asarray(applied_mps2) < 0.0), 1.0, 0.0)

    def floor_zero(self, value):
        return np.maximum(value, 0.0)


class ScalarOps:
    """Exact evaluation on Python floats: the simulator's hot path."""

    def braking(self, speed_mps: float, applied_mps2: float) -> float:
        return 1.0 if (speed_mps <= 0.0 or applied_mps2 < 0.0) else 0.0

    def floor_zero(self, value: float) -> float:
        return value if value > 0.0 else 0.0


EXACT = ExactOps()
SCALAR = ScalarOps()
