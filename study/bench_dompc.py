"""Timing do-mpc's scenario MPC on a problem like ours, for ``driverloop bench``.

do-mpc builds a robust MPC whose scenario tree branches over the values of uncertain
parameters for the first ``n_robust`` steps, all branches weighted alike. With the five
error values of W and ``n_robust = 2`` that is 25 scenarios, the size of our SMPC's
trees (about 20). The model is the same Eq. 1 and Eq. 2, evaluated by the same ``sim``
code with the same smoothed ops, and the same fuel, speed-tracking and effort terms
(there is no vehicle ahead and no red light, which only simplifies do-mpc's problem).
do-mpc weighs scenarios uniformly, so only its solve time is comparable.
"""

import time
import warnings

import numpy as np

from assist.mpc_problem import MpcWeights
from assist.smoothing import SmoothOps
from sim.fuel import fuel_rate_mlps
from sim.params import FuelParams, VehicleParams
from sim.vehicle import step as vehicle_step


def time_do_mpc(states: list[tuple[float, float, float]], values_mps2: np.ndarray, n_robust: int = 2,
                horizon: int = 10, step_s: float = 0.5) -> dict | None:
    """Median and p95 make_step time over ``(position, speed, target speed)`` states; None without do-mpc."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import do_mpc
    except ImportError:
        return None
    vehicle, fuel, w, ops = VehicleParams(), FuelParams(), MpcWeights(), SmoothOps()
    model = do_mpc.model.Model("discrete")
    s, v = model.set_variable("_x", "s"), model.set_variable("_x", "v")
    u = model.set_variable("_u", "u")
    omega = model.set_variable("_p", "omega")
    target = model.set_variable("_tvp", "target")
    uf = u + omega
    s_next, v_next = vehicle_step(s, v, uf, step_s, vehicle, ops)
    model.set_rhs("s", s_next)
    model.set_rhs("v", v_next)
    stage = (w.fuel_per_m * fuel_rate_mlps(v, uf, vehicle, fuel, ops) / (v + 1.0)
             + w.speed * (v_next - target) ** 2 + w.control * uf * uf)
    model.set_expression("stage", stage)
    model.setup()
    mpc = do_mpc.controller.MPC(model)
    mpc.settings.n_horizon, mpc.settings.t_step, mpc.settings.n_robust = horizon, step_s, n_robust
    mpc.settings.store_full_solution = False
    mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0}
    mpc.set_objective(lterm=model.aux["stage"], mterm=model.x["v"] * 0)
    mpc.set_rterm(u=0.0)  # our cost has no term on control changes either
    mpc.bounds["lower", "_u", "u"] = vehicle.u_min_mps2 - values_mps2.min()
    mpc.bounds["upper", "_u", "u"] = vehicle.u_max_mps2 - values_mps2.max()
    mpc.bounds["upper", "_x", "v"] = vehicle.v_max_mps
    mpc.set_uncertainty_values(omega=np.asarray(values_mps2, dtype=float))
    current = {"target": 15.0}
    template = mpc.get_tvp_template()

    def tvp(_t):
        for k in range(horizon + 1):
            template["_tvp", k, "target"] = current["target"]
        return template

    mpc.set_tvp_fun(tvp)
    mpc.setup()
    times = []
    for position, speed, target_speed in states:
        current["target"] = target_speed
        x0 = np.array([[position], [speed]])
        mpc.x0 = x0
        mpc.set_initial_guess()
        t0 = time.perf_counter()
        mpc.make_step(x0)
        times.append((time.perf_counter() - t0) * 1e3)
    return {"scenarios": len(values_mps2) ** n_robust, "median_ms": float(np.median(times)),
            "p95_ms": float(np.percentile(times, 95))}
