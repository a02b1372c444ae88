"""``driverloop bench``: solve times of the MPC solvers on recorded SMPC problems.

The problem set is recorded deterministically from seeded SMPC episodes of the paper's
scenario 1 (every vehicle's problem at every step, until there are enough), so it is the
same on every machine. Each backend solves every problem from the same start, the
shifted previous plan, and is timed in the same run, so speeds compare as ratios:

* ``smpc``: the solve the controllers do: ``sqp``, rescued when it stalls (a smoother
  sqp, then IPOPT, continuing from where it stopped);
* ``sqp``: the fast solver alone (CasADi sqpmethod with daqp; compiled at large capacities);
* ``ipopt-cold``: IPOPT from its defaults, the plan only as a first guess;
* ``ipopt-warm``: IPOPT with its warm-start settings (small initial barrier parameter);
* ``do-mpc``: if it is installed (``pip install 'driverloop[bench]'``), do-mpc's scenario
  MPC on a tree of about the same size (time only: it weighs scenarios uniformly).

Every problem is solved at the scenario capacity the controller would use for it.

Objective agreement is the relative difference from ``ipopt-cold``; the problem is
multi-modal (the zeta kink), so both its largest value and the share within 1e-6 are
reported, with the sign saying which solver found the lower cost.
"""

import json
import sys
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from assist.mpc_controller import MpcConfig, ProblemLibrary, solve_with_rescue
from assist.mpc_problem import ProblemData
from assist.solvers import SolveResult
from drivermodel.profile import load_profile
from sim.episode import run_episode
from sim.params import FuelParams, VehicleParams
from study.bench_dompc import time_do_mpc
from study.episodes import build_controllers, build_drivers
from study.errors import InputError
from study.subcommand import add_subcommand
from study.scenario import load_scenario, with_overrides

EXAMPLES = """examples:
  driverloop bench
  driverloop bench --problems 400 --json
"""


@dataclass(frozen=True, eq=False)
class Recorded:
    data: ProblemData
    start: np.ndarray


def add_parser(subparsers) -> None:
    p = add_subcommand(
        subparsers, "bench", help="time the MPC solvers on recorded SMPC problems",
        description=__doc__.splitlines()[0],
        examples=EXAMPLES, run=run)
    p.add_argument("--problems", type=int, default=240, help="how many recorded problems (default 240)")
    p.add_argument("--seed", type=int, default=0, help="seed of the episodes they are recorded from")
    p.add_argument("--json", action="store_true", help="print the results as JSON")


def record_problems(count: int, seed: int) -> list[Recorded]:
    """SMPC problems as they arise in episodes of paper-1, with their warm starts."""
    recorded: list[Recorded] = []
    while len(recorded) < count:
        scenario = with_overrides(load_scenario("paper-1"), controller="smpc", duration_s=60.0)
        drivers = build_drivers(scenario, seed)
        controllers = build_controllers(scenario, drivers, seed)
        for c in controllers:
            c.recorder = lambda data, scenarios, c=c: recorded.append(Recorded(
                data, np.zeros(c.config.horizon_steps) if c._previous is None
                else np.append(c._previous[1:], c._previous[-1])))
        run_episode(scenario.world, controllers, drivers, seed)
        seed += 1
    return recorded[:count]


def run(args) -> int:
    if args.problems < 10:
        raise InputError(f"--problems: expected at least 10, got {args.problems}")
    problems = record_problems(args.problems, args.seed)
    config, vehicle, fuel = MpcConfig(), VehicleParams(), FuelParams()
    sizes = [p.data.errors_mps2.shape[0] for p in problems]
    results = {name: [] for name in ("smpc", "sqp", "ipopt-cold", "ipopt-warm")}
    for rec in tqdm(problems, desc="bench", unit="problem", file=sys.stderr, disable=None):
        capacity = next(c for c in config.capacities if c >= rec.data.errors_mps2.shape[0])
        result, solve_ms, _ = solve_with_rescue(vehicle, fuel, config, 0.5, rec.data, [rec.start])
        results["smpc"].append(result if result is not None else _failed(solve_ms))
        for name, solver_name in (("sqp", "sqp"), ("ipopt-cold", "ipopt"), ("ipopt-warm", "ipopt-backup")):
            problem, solver = ProblemLibrary.get(vehicle, fuel, config, 0.5, capacity, solver_name)
            lower, upper = problem.control_bounds(rec.data.errors_mps2)
            results[name].append(solver.solve(problem.pack(rec.data), lower, upper, rec.start))
    rows = summarise(results)
    values = load_profile("paper-scenario-1").bins.values_mps2
    do_mpc = time_do_mpc([(p.data.position_m, p.data.speed_mps, p.data.target_speed_mps) for p in problems[:60]],
                         values)
    if do_mpc is not None:  # time only: do-mpc weighs its scenarios uniformly
        rows.append({"name": f"do-mpc ({do_mpc['scenarios']} scen.)", "median_ms": do_mpc["median_ms"],
                     "p95_ms": do_mpc["p95_ms"],
                     "speedup_vs_ipopt_cold": _median(results["ipopt-cold"]) / do_mpc["median_ms"],
                     "speedup_vs_ipopt_warm": _median(results["ipopt-warm"]) / do_mpc["median_ms"],
                     "max_rel_objective_diff": float("nan")})
    document = {"backends": rows, "scenarios": int(np.median(sizes)), "problems": len(problems),
                "capacities": sorted({next(c for c in config.capacities if c >= k) for k in sizes})}
    if args.json:
        print(json.dumps(document, indent=2))
        return 0
    print(f"{len(problems)} SMPC problems recorded from paper-1 episodes; tree size median {int(np.median(sizes))} "
          f"(max {max(sizes)}); each solved at the capacity the controller uses {document['capacities']}")
    print(f"{'backend':<19}{'median_ms':>10}{'p95_ms':>9}{'x_cold':>8}{'x_warm':>8}{'failed':>8}"
          f"{'max_rel_diff':>14}{'within_1e-6':>13}{'lower_cost':>12}")
    for r in rows:
        print(f"{r['name']:<19}{r['median_ms']:>10.2f}{r['p95_ms']:>9.2f}{r['speedup_vs_ipopt_cold']:>8.1f}"
              f"{r['speedup_vs_ipopt_warm']:>8.1f}{r.get('failed', 0):>8}{r['max_rel_objective_diff']:>14.2e}"
              f"{r.get('share_within_1e-6', float('nan')):>13.2f}{r.get('share_lower_cost', float('nan')):>12.2f}")
    print("smpc: the controllers' solve (sqp, rescued by a smoother sqp and then IPOPT when it stalls); "
          "sqp: the fast solver alone.")
    return 0


def _failed(solve_ms: float) -> SolveResult:
    return SolveResult(np.full(10, np.nan), np.nan, False, -1, "failed", solve_ms)


def _median(results) -> float:
    return float(np.median([r.solve_ms for r in results]))


def summarise(results: dict) -> list[dict]:
    reference = np.array([r.objective for r in results["ipopt-cold"]])
    medians = {name: _median(rs) for name, rs in results.items()}
    rows = []
    for name, rs in results.items():
        objective = np.array([r.objective for r in rs])
        diff = (objective - reference) / np.maximum(np.abs(reference), 1e-9)
        ok = np.array([r.success for r in rs])
        rows.append({
            "name": name, "median_ms": medians[name], "p95_ms": float(np.percentile([r.solve_ms for r in rs], 95)),
            "speedup_vs_ipopt_cold": medians["ipopt-cold"] / medians[name],
            "speedup_vs_ipopt_warm": medians["ipopt-warm"] / medians[name],
            "max_rel_objective_diff": float(np.max(np.abs(diff[ok]))) if ok.any() else float("nan"),
            "share_within_1e-6": float(np.mean(np.abs(diff[ok]) <= 1e-6)) if ok.any() else float("nan"),
            "share_lower_cost": float(np.mean(diff[ok] < -1e-6)) if ok.any() else float("nan"),
            "failed": int((~ok).sum())})
    return rows


