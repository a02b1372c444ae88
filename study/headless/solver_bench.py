"""The solver bench: solve times of the MPC solvers on recorded SMPC problems (``driverloop bench``).

The problem set is recorded deterministically from seeded SMPC episodes of the paper's
scenario 1 (every vehicle's problem at every step, until there are enough), so it is the
same on every machine. Each backend solves every problem from the same start, the
shifted previous plan, and is timed in the same run, so speeds compare as ratios:

* ``smpc``: the solve the controllers do: ``sqp``, rescued when it stalls (a smoother
  sqp, then IPOPT, continuing from where it stopped);
* ``sqp``: the fast solver alone (CasADi sqpmethod with daqp; compiled at large capacities);
* ``ipopt-cold``: IPOPT from its defaults, the plan only as a first guess;
* ``ipopt-warm``: IPOPT with its warm-start settings (small initial barrier parameter),
  the plan as its primal start only, as the controllers' rescue uses it;
* ``ipopt-warm-dual``: IPOPT warm-started from the plan and the multipliers that go
  with it: those of the solve that produced the plan (the ``smpc`` solve of the same
  vehicle's previous problem), shifted by one step like the plan (:func:`shifted_duals`),
  with IPOPT's warm-start settings for a primal-dual start (:data:`DUAL_WARM_START`);
  a problem with no such solve before it (an episode's first, or after a fallback)
  starts with zero multipliers;
* ``do-mpc``: if it is installed (``pip install 'driverloop[bench]'``), do-mpc's scenario
  MPC on a tree of about the same size. It solves a different problem (it weighs
  scenarios uniformly, with no vehicle ahead and no red light), so only its time is
  printed, with no speed-up or agreement columns (null in ``--json``).

Every problem is solved at the scenario capacity the controller would use for it.

Objective agreement is the relative difference from ``ipopt-cold``; the problem is
multi-modal (the zeta kink), so both its largest value and the share within 1e-6 are
reported, with the sign saying which solver found the lower cost.

For comparison, :func:`time_do_mpc` times do-mpc, which builds a robust MPC whose scenario tree branches over the values of uncertain
parameters for the first ``n_robust`` steps, all branches weighted alike. With the five
error values of W and ``n_robust = 2`` that is 25 scenarios, the size of our SMPC's
trees (about 20). The model is the same Eq. 1 and Eq. 2, evaluated by the same ``sim``
code with the same smoothed ops, and the same fuel, speed-tracking and effort terms
(there is no vehicle ahead and no red light, which only simplifies do-mpc's problem).
do-mpc weighs scenarios uniformly, so only its solve time is comparable.
"""

import sys
import time
import warnings
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from assist.mpc_controller import MpcConfig, ProblemLibrary, solve_with_rescue
from assist.mpc_problem import MpcWeights, ProblemData
from assist.smoothing import SmoothOps
from assist.solvers import IpoptSolver, SolveResult
from sim.episode import run_episode
from sim.fuel import fuel_rate_mlps
from sim.params import FuelParams, VehicleParams
from sim.vehicle import step as vehicle_step
from study.episodes import build_controllers, build_drivers
from study.scenario import load_scenario, with_overrides

DUAL_WARM_START = {"ipopt.mu_init": 1e-4, "ipopt.warm_start_bound_push": 1e-6,
                   "ipopt.warm_start_mult_bound_push": 1e-6}
"""IPOPT's settings for a start with multipliers: a small barrier parameter, so the
start is not pulled back to the central path, and small pushes off the bounds."""
IPOPT_ROWS = ("ipopt-cold", "ipopt-warm", "ipopt-warm-dual")
"""The rows speed-ups are given against, each its own column."""


@dataclass(frozen=True, eq=False)
class Recorded:
    """One recorded problem, its warm start and where that start came from.

    ``previous`` is the index of the same vehicle's previous problem, whose solve gave
    the plan ``start`` is shifted from; None for a first problem or after a fallback.
    """

    data: ProblemData
    start: np.ndarray
    previous: int | None = None


def record_problems(count: int, seed: int) -> list[Recorded]:
    """SMPC problems as they arise in episodes of paper-1, with their warm starts."""
    recorded: list[Recorded] = []
    while len(recorded) < count:
        scenario = with_overrides(load_scenario("paper-1"), controller="smpc", duration_s=60.0)
        drivers = build_drivers(scenario, seed)
        controllers = build_controllers(scenario, drivers, seed)
        latest: dict[int, int] = {}  # controller -> index of its latest recorded problem

        def record(data, scenarios, c):
            solved = c._previous is not None and c._shifts == 0  # its plan is from the last solve
            recorded.append(Recorded(
                data, np.zeros(c.config.horizon_steps) if c._previous is None
                else np.append(c._previous[1:], c._previous[-1]), latest.get(id(c)) if solved else None))
            latest[id(c)] = len(recorded) - 1

        for c in controllers:
            c.recorder = lambda data, scenarios, c=c: record(data, scenarios, c)
        run_episode(scenario.world, controllers, drivers, seed)
        seed += 1
    return recorded[:count]


def shifted_duals(previous: SolveResult, capacity: int) -> tuple[np.ndarray, np.ndarray]:
    """The multipliers of ``previous`` shifted by one step, like the plan, for ``capacity`` scenarios.

    The control-bound multipliers drop the first step and repeat the last, as the plan
    does. The speed-limit multipliers are shifted so per scenario; a tree's scenarios
    are not the same from one step to the next, so scenario l of the previous tree
    stands for scenario l of this one, and scenarios it did not have start at zero.
    """
    bounds = np.append(previous.bound_multipliers[1:], previous.bound_multipliers[-1])
    limits = np.zeros((capacity, bounds.size))
    rows = min(capacity, previous.limit_multipliers.shape[0])
    limits[:rows, :-1] = previous.limit_multipliers[:rows, 1:]
    limits[:rows, -1] = previous.limit_multipliers[:rows, -1]
    return bounds, limits


def solve_backends(problems: list[Recorded], config: MpcConfig | None = None) -> tuple[dict, int]:
    """Every backend's result on every problem, and how many warm-dual starts had multipliers."""
    config = config or MpcConfig()
    vehicle, fuel = VehicleParams(), FuelParams()
    results = {name: [] for name in ("smpc", "sqp", *IPOPT_ROWS)}
    dual_solvers: dict[int, IpoptSolver] = {}
    with_duals = 0
    for rec in tqdm(problems, desc="bench", unit="problem", file=sys.stderr, disable=None):
        capacity = next(c for c in config.capacities if c >= rec.data.errors_mps2.shape[0])
        result, solve_ms, _ = solve_with_rescue(vehicle, fuel, config, 0.5, rec.data, [rec.start])
        results["smpc"].append(result if result is not None else _failed(solve_ms))
        for name, solver_name in (("sqp", "sqp"), ("ipopt-cold", "ipopt"), ("ipopt-warm", "ipopt-backup")):
            problem, solver = ProblemLibrary.get(vehicle, fuel, config, 0.5, capacity, solver_name)
            lower, upper = problem.control_bounds(rec.data.errors_mps2)
            results[name].append(solver.solve(problem.pack(rec.data), lower, upper, rec.start))
        # the same problem object serves every solver of this capacity
        if capacity not in dual_solvers:
            dual_solvers[capacity] = IpoptSolver(problem, warm_start=True, warm_start_options=DUAL_WARM_START)
        bounds = limits = None
        source = results["smpc"][rec.previous] if rec.previous is not None else None
        if source is not None and source.bound_multipliers is not None and \
                np.array_equal(np.append(source.controls_mps2[1:], source.controls_mps2[-1]), rec.start):
            bounds, limits = shifted_duals(source, capacity)  # the multipliers of the plan's own solve
            with_duals += 1
        results["ipopt-warm-dual"].append(dual_solvers[capacity].solve(
            problem.pack(rec.data), lower, upper, rec.start, bound_multipliers=bounds, limit_multipliers=limits))
    return results, with_duals


def _failed(solve_ms: float) -> SolveResult:
    return SolveResult(np.full(10, np.nan), np.nan, False, -1, "failed", solve_ms)


def _median(results) -> float:
    return float(np.median([r.solve_ms for r in results]))


def summarise(results: dict) -> list[dict]:
    """One row per backend: times, speed-ups against each IPOPT row, agreement with ``ipopt-cold``."""
    reference = np.array([r.objective for r in results["ipopt-cold"]])
    medians = {name: _median(rs) for name, rs in results.items()}
    rows = []
    for name, rs in results.items():
        objective = np.array([r.objective for r in rs])
        diff = (objective - reference) / np.maximum(np.abs(reference), 1e-9)
        ok = np.array([r.success for r in rs])
        iterations = [r.iterations for r in rs]
        rows.append({
            "name": name, "median_ms": medians[name], "p95_ms": float(np.percentile([r.solve_ms for r in rs], 95)),
            # only where every solve reports them (sqp does not, so neither does smpc, which rescues with IPOPT)
            "median_iterations": float(np.median(iterations)) if min(iterations) >= 0 else None,
            **{speedup_key(ipopt): medians[ipopt] / medians[name] for ipopt in IPOPT_ROWS if ipopt in medians},
            "max_rel_objective_diff": float(np.max(np.abs(diff[ok]))) if ok.any() else float("nan"),
            "share_within_1e-6": float(np.mean(np.abs(diff[ok]) <= 1e-6)) if ok.any() else float("nan"),
            "share_lower_cost": float(np.mean(diff[ok] < -1e-6)) if ok.any() else float("nan"),
            "failed": int((~ok).sum())})
    return rows


def speedup_key(name: str) -> str:
    """The column of the speed-up against the IPOPT row ``name``."""
    return "speedup_vs_" + name.replace("-", "_")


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
