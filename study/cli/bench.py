"""``driverloop bench``: solve times of the MPC solvers on recorded SMPC problems.

What is solved and timed, and how, is :mod:`study.headless.solver_bench`'s.
"""

import json

import numpy as np

from assist.mpc_controller import MpcConfig
from drivermodel.profile import load_profile
from study.cli._subcommand import add_subcommand
from study.errors import InputError
from study.headless.solver_bench import IPOPT_ROWS, record_problems, solve_backends, speedup_key, summarise, time_do_mpc
from study.names import MAX_SEED, check_seed

MIN_PROBLEMS, MAX_PROBLEMS = 10, 2000
"""How many problems ``--problems`` may ask for. Each is recorded from an episode and
solved by every backend in turn, so the run time grows with the count; the bound
(about eight times the default) keeps a mistyped count from running for days."""

EXAMPLES = """examples:
  driverloop bench
  driverloop bench --problems 400 --json
"""



def add_parser(subparsers) -> None:
    p = add_subcommand(
        subparsers, "bench", help="time the MPC solvers on recorded SMPC problems",
        description=__doc__.splitlines()[0],
        examples=EXAMPLES, run=run)
    p.add_argument("--problems", type=int, default=240,
                   help=f"how many recorded problems, {MIN_PROBLEMS} to {MAX_PROBLEMS} (default 240)")
    p.add_argument("--seed", type=int, default=0,
                   help=f"seed of the episodes they are recorded from, 0 to {MAX_SEED} (default 0)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")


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
                     **{speedup_key(name): None for name in IPOPT_ROWS},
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
              + "".join(_cell(r[speedup_key(name)], 8, ".1f") for name in IPOPT_ROWS)
              + f"{_cell(r['failed'], 8, 'd')}{_cell(r['max_rel_objective_diff'], 14, '.2e')}"
              f"{_cell(r['share_within_1e-6'], 13, '.2f')}{_cell(r['share_lower_cost'], 12, '.2f')}")
    print("smpc: the controllers' solve (sqp, rescued by a smoother sqp and then IPOPT when it stalls); "
          "sqp: the fast solver alone.")
    print(f"ipopt-warm: the plan as a primal start; ipopt-warm-dual: the plan and its multipliers "
          f"({with_duals} of {len(problems)} problems had a previous solve to take them from, the rest start at 0).")
    if do_mpc is not None:
        print("do-mpc: time only; it solves another problem (scenarios weighed alike), so no ratios.")
    return 0


def _cell(value, width: int, form: str) -> str:
    """``value`` right-aligned in ``width`` characters, or a dash where there is none."""
    return f"{'-':>{width}}" if value is None or (isinstance(value, float) and np.isnan(value)) \
        else f"{value:>{width}{form}}"
