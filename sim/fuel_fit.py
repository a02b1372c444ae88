"""Smooth fits of SUMO's fuel models, for an optimiser that needs derivatives.

SUMO's HBEFA4 and PHEMlight5 cannot be differentiated by CasADi (one is a table fit with
a cut, the other engine maps), so the MPC that plans for them uses a smooth fit of each
(docs/design.md §3.10). The fit's form follows HBEFA4's own functional family, with its
fuel cut and its standing idle made smooth:

``F(v, a) = st(v) F_s + (1 - st(v)) on(v, a) P(v, a)+``, in ml/s, where

* ``P = p0 + p1 v + p2 a + p3 v^2 + p4 v^3 + p5 a v + p6 a v^2`` (HBEFA4's 7 terms),
  floored smoothly at 0 (``P+``);
* ``on = (1 + tanh((a - a_c(v)) / w)) / 2`` cuts fuel below the coasting deceleration
  ``a_c(v) = c0 + c1 v + c2 v^2``;
* ``st = (1 - tanh((v - v_s) / w_s)) / 2`` blends to the standing rate F_s below v_s.

a is the net acceleration of Eq. 1, ``u^f - k_d v^2 - mu g - g theta``. The coefficients
are fitted by ``bench/fit_fuel_models.py`` from the SUMO binary's own outputs over the
vehicle's (v, u^f) envelope and shipped in ``data/fuel_fits/<model>.json`` with their
fit error; no SUMO table is copied into the project.
"""

import json
from dataclasses import dataclass
from functools import cache

import numpy as np

from driverloop_data import resource
from sim.params import VehicleParams

FITTED_MODELS = ("hbefa4", "phemlight5")
"""The SUMO models with a shipped smooth fit."""
OBJECTIVES = ("eq2", "eq2-braked") + FITTED_MODELS + ("sumo", "sumo-max")
"""The fuel an MPC's cost can price: Eq. 2, Eq. 2 with the braked speed's fuel
(:func:`sim.fuel.braked_fuel_rate_mlps`), one fit, ``sumo`` (the mean of every fit) or
``sumo-max`` (their smooth maximum: what the dearest model charges)."""
MAX_SMOOTHING_MLPS = 0.01
"""Width of ``sumo-max``'s smooth maximum, ``(x + y + sqrt((x - y)^2 + w^2)) / 2`` (ml/s)."""
PARAMETERS = ("p0", "p1", "p2", "p3", "p4", "p5", "p6", "c0", "c1", "c2", "width_mps2", "standing_mps",
              "standing_width_mps", "standing_rate_mlps")
"""The fit's coefficients, in the order of its parameter vector."""


@dataclass(frozen=True)
class FuelFit:
    """One model's smooth fit (module docstring) and how well it fits.

    Attributes
    ----------
    model, vehicle_class, sumo_version : str
        What was fitted, with which class and SUMO.
    coefficients : tuple of float
        In the order of :data:`PARAMETERS`.
    rms_error_mlps, relative_rms_error : float
        Over the fitting grid: the root mean square error, and it over the mean rate.
    """

    model: str
    vehicle_class: str
    sumo_version: str
    coefficients: tuple[float, ...]
    rms_error_mlps: float
    relative_rms_error: float

    def rate_mlps(self, speed_mps, applied_mps2, vehicle: VehicleParams, tanh=np.tanh):
        """The fitted fuel rate at speed v and applied control u^f, in ml/s.

        ``tanh`` is ``numpy.tanh`` for numbers or ``casadi.tanh`` for symbols.
        """
        return fitted_rate_mlps(self.coefficients, speed_mps, applied_mps2, vehicle, tanh)


def fitted_rate_mlps(coefficients, speed_mps, applied_mps2, vehicle: VehicleParams, tanh=np.tanh):
    """The rate of the fit's form (module docstring) for a parameter vector, in ml/s."""
    p0, p1, p2, p3, p4, p5, p6, c0, c1, c2, width, v_s, w_s, idle = coefficients
    v = speed_mps
    a = applied_mps2 - vehicle.drag_per_mass * v * v - vehicle.rolling_mps2 - vehicle.grade_mps2
    poly = p0 + v * (p1 + v * (p3 + v * p4)) + a * (p2 + v * (p5 + v * p6))
    positive = 0.5 * (poly + (poly * poly + 1e-4) ** 0.5)
    on = 0.5 * (1.0 + tanh((a - (c0 + v * (c1 + v * c2))) / width))
    standing = 0.5 * (1.0 - tanh((v - v_s) / w_s))
    return standing * idle + (1.0 - standing) * on * positive


def objective_models(objective: str) -> tuple[str, ...]:
    """The fitted models whose rates a fuel objective combines (none for ``eq2`` and ``eq2-braked``)."""
    return {"eq2": (), "eq2-braked": (), "sumo": FITTED_MODELS, "sumo-max": FITTED_MODELS}.get(objective, (objective,))


def objective_rate_mlps(objective: str, speed_mps, applied_mps2, vehicle: VehicleParams, tanh=np.tanh, sqrt=np.sqrt):
    """The fuel rate a fitted objective prices (ml/s): one fit's, their mean (``sumo``) or their
    smooth maximum (``sumo-max``). ``tanh`` and ``sqrt`` are numpy's or CasADi's."""
    rates = [load_fuel_fit(m).rate_mlps(speed_mps, applied_mps2, vehicle, tanh) for m in objective_models(objective)]
    if objective != "sumo-max":
        return sum(rates) / len(rates)
    highest = rates[0]
    for rate in rates[1:]:
        highest = 0.5 * (highest + rate + sqrt((highest - rate) ** 2 + MAX_SMOOTHING_MLPS ** 2))
    return highest


@cache
def load_fuel_fit(model: str) -> FuelFit:
    """The shipped fit of ``model`` (one of :data:`FITTED_MODELS`)."""
    document = json.loads(resource(f"fuel_fits/{model}.json").read_text())
    coefficients = tuple(float(document["coefficients"][name]) for name in PARAMETERS)
    return FuelFit(document["model"], document["vehicle_class"], document["sumo_version"], coefficients,
                   float(document["rms_error_mlps"]), float(document["relative_rms_error"]))
