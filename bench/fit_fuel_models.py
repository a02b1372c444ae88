"""Fit the smooth fuel models the MPC can plan with (``controller.mpc.fuel_model``) to SUMO's.

    python bench/fit_fuel_models.py [--write]

Scores a grid over the paper's vehicle envelope (v in [0, v_max], u^f in [u_min,
u_max]) with SUMO's own ``emissionsDrivingCycle`` (one call per model), fits the form of
:mod:`sim.fuel_fit` by least squares (``scipy.optimize.least_squares``) and prints a table
of the fit errors: over the grid, and over the fuel of whole episodes of the paper's
scenario 1 (one vehicle, ``glosa`` and ``none``, seeds 0-3). ``--write`` stores the
coefficients and errors in ``data/fuel_fits/<model>.json``.
"""

import argparse
import json
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from sim.fuel_fit import FITTED_MODELS, PARAMETERS, fitted_rate_mlps
from sim.fuel_models import PETROL_DENSITY_G_PER_L, ScoringConfig, score_trace
from sim.params import FuelParams, VehicleParams
from sim.sumo_emissions import fuel_rates_mgps, sumo_version
from sim.vehicle import net_acceleration
from study.episodes import run_scenario
from study.scenario import load_scenario, with_overrides

FITS = Path(__file__).resolve().parent.parent / "data" / "fuel_fits"
START = (0.6, 0.01, 0.2, 0.0, 0.0, 0.05, 0.0, -0.1, -0.015, 0.0, 0.03, 1.0, 0.3)
LOWER = (-5, -1, -5, -1, -1, -5, -1, -3, -1, -1, 0.005, 0.0, 0.05)
UPPER = (5, 1, 5, 1, 1, 5, 1, 1, 1, 1, 0.5, 5.0, 2.0)
"""Start and bounds of every coefficient but the standing rate, which is SUMO's own at (0, 0)."""


def envelope(vehicle: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
    """Speeds and applied controls on a grid over the vehicle's envelope; standing, only the held
    car (a car pulling away is moving by the next step)."""
    v, u = np.meshgrid(np.arange(0.0, vehicle.v_max_mps + 1e-9, 0.25),
                       np.arange(vehicle.u_min_mps2, vehicle.u_max_mps2 + 1e-9, 0.05), indexing="ij")
    v, u = v.ravel(), u.ravel()
    held = (v > 0.0) | (u <= 0.0)
    return v[held], u[held]


def sumo_rates_mlps(speeds, applied, vehicle: VehicleParams, emission_class: str) -> np.ndarray:
    """SUMO's rate at each (v, u^f), with a the net acceleration, in ml/s (at v = 0 a car cannot brake)."""
    accel = net_acceleration(speeds, applied, vehicle)
    accel = np.where(speeds <= 0.0, np.maximum(accel, 0.0), accel)
    return fuel_rates_mgps(speeds, accel, emission_class, 1.0) / PETROL_DENSITY_G_PER_L


def fit(speeds, applied, rates, standing_rate_mlps: float, vehicle: VehicleParams) -> np.ndarray:
    """The least-squares coefficients of :func:`sim.fuel_fit.fitted_rate_mlps` for these rates, with
    the standing rate given."""
    def residuals(p):
        return fitted_rate_mlps((*p, standing_rate_mlps), speeds, applied, vehicle) - rates
    found = least_squares(residuals, START, bounds=(LOWER, UPPER), x_scale="jac", max_nfev=5000).x
    return np.append(found, standing_rate_mlps)


def episode_errors(model: str, coefficients, vehicle: VehicleParams, scoring: ScoringConfig) -> list[float]:
    """Relative error of the fit's total fuel against SUMO's over whole episodes."""
    errors = []
    for controller in ("glosa", "none"):
        scenario = with_overrides(load_scenario("paper-1"), controller=controller, vehicles=1)
        for seed in range(4):
            rows = run_scenario(scenario, seed).trajectory
            v, u = rows["speed_mps"].to_numpy(), rows["applied_control_mps2"].to_numpy()
            sumo = score_trace(v, u, scenario.world.step_s, vehicle, FuelParams(), scoring).step_fuel_ml[model].sum()
            fitted = (fitted_rate_mlps(coefficients, v, u, vehicle) * scenario.world.step_s).sum()
            errors.append(fitted / sumo - 1.0)
    return errors


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--write", action="store_true", help="store the fits in data/fuel_fits/")
    args = parser.parse_args()
    vehicle, scoring = VehicleParams(), ScoringConfig(models=FITTED_MODELS)
    speeds, applied = envelope(vehicle)
    print("| model | class | grid points | rms error (ml/s) | rms / mean rate | episode fuel error, mean [min, max] |")
    print("|---|---|---|---|---|---|")
    for model in FITTED_MODELS:
        emission_class = scoring.vehicle_class(model)
        rates = sumo_rates_mlps(speeds, applied, vehicle, emission_class)
        idle = float(fuel_rates_mgps(np.zeros(1), np.zeros(1), emission_class, 1.0)[0]) / PETROL_DENSITY_G_PER_L
        coefficients = fit(speeds, applied, rates, idle, vehicle)
        rms = float(np.sqrt(np.mean((fitted_rate_mlps(coefficients, speeds, applied, vehicle) - rates) ** 2)))
        relative = rms / float(np.mean(rates))
        episodes = episode_errors(model, coefficients, vehicle, scoring)
        print(f"| {model} | {emission_class} | {len(rates)} | {rms:.4f} | {relative:.3f} | "
              f"{100 * np.mean(episodes):+.2f}% [{100 * min(episodes):+.2f}, {100 * max(episodes):+.2f}] |")
        if args.write:
            FITS.mkdir(exist_ok=True)
            (FITS / f"{model}.json").write_text(json.dumps({
                "model": model, "vehicle_class": emission_class, "sumo_version": sumo_version(),
                "made_by": "bench/fit_fuel_models.py --write",
                "form": "sim.fuel_fit.fitted_rate_mlps, ml/s at (v, u^f) of the paper's vehicle",
                "coefficients": dict(zip(PARAMETERS, map(float, coefficients))),
                "rms_error_mlps": rms, "relative_rms_error": relative,
                "episode_fuel_errors": [float(e) for e in episodes]}, indent=2) + "\n")


if __name__ == "__main__":
    main()
