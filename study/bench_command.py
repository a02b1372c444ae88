"""``driverloop bench``: solve times of the MPC solvers on recorded SMPC problems.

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
"""

import json
import sys
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from assist.mpc_controller import MpcConfig, ProblemLibrary, solve_with_rescue
from assist.mpc_problem import ProblemData
from assist.solvers import IpoptSolver, SolveResult
from drivermodel.profile import load_profile
from sim.episode import run_episode
from sim.params import FuelParams, VehicleParams
from study.bench_dompc import time_do_mpc
from study.episodes import build_controllers, build_drivers
from study.errors import InputError
from study.subcommand import add_subcommand
from study.names import check_seed
from study.scenario import load_scenario, with_overrides

MIN_PROBLEMS, MAX_PROBLEMS = 10, 2000
"""How many problems ``--problems`` may ask for. Each is recorded from an episode and
solved by every backend in turn, so the run time grows with the count; the bound
(about eight times the default) keeps a mistyped count from running for days."""

EXAMPLES = """examples:
  driverloop bench
  driverloop bench --problems 400 --json
"""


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


def add_parser(subparsers) -> None:
    p = add_subcommand(
        subparsers, "bench", help="time the MPC solvers on recorded SMPC problems",
        description=__doc__.splitlines()[0],
        examples=EXAMPLES, run=run)
    p.add_argument("--problems", type=int, default=240,
                   help=f"how many recorded problems, {MIN_PROBLEMS} to {MAX_PROBLEMS} (default 240)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the episodes they are recorded from, an integer >= 0 (default 0)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")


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


def run(args) -> int:
    if not MIN_PROBLEMS <= args.problems <= MAX_PROBLEMS:
        raise InputError(f"--problems: expected {MIN_PROBLEMS} to {MAX_PROBLEMS} problems, got {args.problems}")
    check_seed(args.seed)
    problems = record_problems(args.problems, args.seed)
    config = MpcConfig()
    sizes = [p.data.errors_mps2.shape[0] for p in problems]
    results, with_duals = solve_backends(problems, config)
    rows = summarise(results)
    values = load_profile("paper-scenario-1").bins.values_mps2
    do_mpc = time_do_mpc([(p.data.position_m, p.data.speed_mps, p.data.target_speed_mps) for p in problems[:60]],
                         values)
    if do_mpc is not None:  # time only: do-mpc solves another problem (uniform weights), so no ratios
        rows.append({"name": f"do-mpc ({do_mpc['scenarios']} scen.)", "median_ms": do_mpc["median_ms"],
                     "p95_ms": do_mpc["p95_ms"], "median_iterations": None,
                     **{_speedup_key(name): None for name in IPOPT_ROWS},
                     "max_rel_objective_diff": None, "share_within_1e-6": None, "share_lower_cost": None,
                     "failed": None})
    document = {"backends": rows, "scenarios": int(np.median(sizes)), "problems": len(problems),
                "capacities": sorted({next(c for c in config.capacities if c >= k) for k in sizes}),
                "dual_starts": with_duals}
    if args.json:
        print(json.dumps(document, indent=2))
        return 0
    print(f"{len(problems)} SMPC problems recorded from paper-1 episodes; tree size median {int(np.median(sizes))} "
          f"(max {max(sizes)}); each solved at the capacity the controller uses {document['capacities']}")
    print(f"{'backend':<19}{'median_ms':>10}{'p95_ms':>9}{'iters':>7}{'x_cold':>8}{'x_warm':>8}{'x_dual':>8}"
          f"{'failed':>8}{'max_rel_diff':>14}{'within_1e-6':>13}{'lower_cost':>12}")
    for r in rows:
        print(f"{r['name']:<19}{r['median_ms']:>10.2f}{r['p95_ms']:>9.2f}{_cell(r['median_iterations'], 7, '.0f')}"
              + "".join(_cell(r[_speedup_key(name)], 8, ".1f") for name in IPOPT_ROWS)
              + f"{_cell(r['failed'], 8, 'd')}{_cell(r['max_rel_objective_diff'], 14, '.2e')}"
              f"{_cell(r['share_within_1e-6'], 13, '.2f')}{_cell(r['share_lower_cost'], 12, '.2f')}")
    print("smpc: the controllers' solve (sqp, rescued by a smoother sqp and then IPOPT when it stalls); "
          "sqp: the fast solver alone.")
    print(f"ipopt-warm: the plan as a primal start; ipopt-warm-dual: the plan and its multipliers "
          f"({with_duals} of {len(problems)} problems had a previous solve to take them from, the rest start at 0).")
    if do_mpc is not None:
        print("do-mpc: time only; it solves another problem (scenarios weighed alike), so no ratios.")
    return 0


def _speedup_key(name: str) -> str:
    return "speedup_vs_" + name.replace("-", "_")


def _cell(value, width: int, form: str) -> str:
    """``value`` right-aligned in ``width`` characters, or a dash where there is none."""
    return f"{'-':>{width}}" if value is None or (isinstance(value, float) and np.isnan(value)) \
        else f"{value:>{width}{form}}"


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
            **{_speedup_key(ipopt): medians[ipopt] / medians[name] for ipopt in IPOPT_ROWS if ipopt in medians},
            "max_rel_objective_diff": float(np.max(np.abs(diff[ok]))) if ok.any() else float("nan"),
            "share_within_1e-6": float(np.mean(np.abs(diff[ok]) <= 1e-6)) if ok.any() else float("nan"),
            "share_lower_cost": float(np.mean(diff[ok] < -1e-6)) if ok.any() else float("nan"),
            "failed": int((~ok).sum())})
    return rows
