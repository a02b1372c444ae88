"""Smoothed model ops for the optimiser (a documented approximation, never simulated).

The MPC evaluates the very same Eq. 1 and Eq. 2 code as the simulator, through these
ops instead of the exact ones. IPOPT needs derivatives, so:

* the braking/idling switch zeta of Eq. 2 becomes ``(1 - tanh(u^f / sigma)) / 2`` for
  the pedal, combined with ``(1 - tanh(v / sigma_v)) / 2`` for standing;
* ``max(0, x)`` (the speed floor of Eq. 1, the fuel floor of Eq. 2) becomes
  ``(x + sqrt(x^2 + w^2)) / 2``.

The width ``sigma`` sets how much a driver's error costs near the kink (docs/design.md §3.5):
0.05 m/s^2 parks plans just above it, 0.01 m/s^2 lets them glide in fuel cut.
"""

from dataclasses import dataclass
from numbers import Real

import casadi as ca

from sim.validation import require


@dataclass(frozen=True)
class SmoothOps:
    """CasADi ops with smoothed switches.

    Attributes
    ----------
    zeta_width_mps2 : float
        sigma of the pedal switch, in m/s^2.
    standing_width_mps : float
        Width of the standing switch, in m/s.
    floor_width : float
        w of the smooth max(0, x), in the units of x.
    """

    zeta_width_mps2: float = 0.01
    standing_width_mps: float = 0.1
    floor_width: float = 0.02

    def __post_init__(self):
        # A width of 0 divides by zero in tanh(u / sigma): NaN everywhere in the optimiser.
        # The problem builds its ops with a symbolic sigma (for continuation); only numbers are checked.
        for name in ("zeta_width_mps2", "standing_width_mps", "floor_width"):
            value = getattr(self, name)
            if isinstance(value, Real):
                require(value > 0, name, "a number > 0", value)

    def braking(self, speed_mps, applied_mps2):
        pedal = 0.5 * (1.0 - ca.tanh(applied_mps2 / self.zeta_width_mps2))
        standing = 0.5 * (1.0 - ca.tanh(speed_mps / self.standing_width_mps))
        return 1.0 - (1.0 - pedal) * (1.0 - standing)

    def floor_zero(self, value):
        return smooth_positive(value, self.floor_width)


def smooth_positive(value, width: float):
    """A smooth max(0, value): ``(x + sqrt(x^2 + w^2)) / 2``."""
    return 0.5 * (value + ca.sqrt(value * value + width * width))
