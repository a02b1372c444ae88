"""`driverloop bench`: a primal-dual warm start for IPOPT, and do-mpc's time without ratios."""

import json

import numpy as np
import pytest

import study.cli.bench as bench_command
import study.headless.solver_bench as bench
from assist.mpc_controller import MpcConfig
from assist.mpc_problem import MpcProblem, ProblemData
from assist.solvers import IpoptSolver, SolveResult
from sim.params import FuelParams, VehicleParams
from study.cli import main


def test_ipopt_started_at_an_optimum_with_its_multipliers_needs_fewer_iterations_than_without():
    config, capacity = MpcConfig(), 2
    problem = MpcProblem(VehicleParams(), FuelParams(), config.weights, config.smoothing, config.horizon_steps,
                         0.5, capacity)
    errors = np.random.default_rng(5).normal(0.0, 0.3, (capacity, 10))
    data = ProblemData(0.0, 10.0, 14.0, None, None, 200.0, np.zeros(10, dtype=bool), errors,
                       np.full(capacity, 1.0 / capacity), 0.2, np.array([]))
    params, (lower, upper) = problem.pack(data), problem.control_bounds(errors)
    optimum = IpoptSolver(problem).solve(params, lower, upper, np.zeros(10))
    warm = IpoptSolver(problem, warm_start=True, warm_start_options=bench.DUAL_WARM_START)
    with_duals = warm.solve(params, lower, upper, optimum.controls_mps2,
                            bound_multipliers=optimum.bound_multipliers, limit_multipliers=optimum.limit_multipliers)
    primal_only = warm.solve(params, lower, upper, optimum.controls_mps2)
    assert optimum.success and with_duals.success and primal_only.success
    assert with_duals.iterations < primal_only.iterations
    assert abs(with_duals.objective - optimum.objective) <= 1e-8 * abs(optimum.objective)


def test_the_previous_multipliers_are_shifted_one_step_like_the_plan():
    previous = SolveResult(np.zeros(3), 0.0, True, 5, "ok", 1.0, None, np.array([1.0, 2.0, 3.0]),
                           np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]))
    bounds, limits = bench.shifted_duals(previous, capacity=3)
    np.testing.assert_array_equal(bounds, [2.0, 3.0, 3.0])
    np.testing.assert_array_equal(limits, [[2.0, 3.0, 3.0], [5.0, 6.0, 6.0], [0.0, 0.0, 0.0]])
    _, fewer = bench.shifted_duals(previous, capacity=1)
    np.testing.assert_array_equal(fewer, [[2.0, 3.0, 3.0]])


def test_bench_reports_both_warm_starts_and_do_mpc_without_speedups(monkeypatch, capsys):
    monkeypatch.setattr(bench_command, "time_do_mpc", lambda states, values: {"scenarios": 25, "median_ms": 100.0,
                                                                      "p95_ms": 120.0})
    assert main(["bench", "--problems", "10", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    rows = {row["name"]: row for row in doc["backends"]}
    assert {"ipopt-warm", "ipopt-warm-dual"} <= set(rows)
    # each vehicle's first problem has no solve before it; every later one takes that solve's multipliers
    assert doc["dual_starts"] >= 5
    for name in ("smpc", "sqp", "ipopt-cold", "ipopt-warm", "ipopt-warm-dual"):
        row = rows[name]
        expected = {key: rows[ipopt]["median_ms"] / row["median_ms"]
                    for key, ipopt in (("speedup_vs_ipopt_cold", "ipopt-cold"), ("speedup_vs_ipopt_warm", "ipopt-warm"),
                                       ("speedup_vs_ipopt_warm_dual", "ipopt-warm-dual"))}
        assert {key: row[key] for key in expected} == expected
    do_mpc = rows["do-mpc (25 scen.)"]
    assert do_mpc["median_ms"] == 100.0
    assert all(do_mpc[key] is None for key in ("speedup_vs_ipopt_cold", "speedup_vs_ipopt_warm",
                                               "speedup_vs_ipopt_warm_dual", "max_rel_objective_diff"))


@pytest.mark.parametrize("argv, named", [(["--problems", "1000000000"], "--problems"),
                                         (["--problems", "2001"], "--problems"), (["--problems", "9"], "--problems"),
                                         (["--problems", "10", "--seed", "-1"], "--seed")])
def test_bench_refuses_problem_counts_beyond_2000_and_negative_seeds_before_recording(argv, named, monkeypatch,
                                                                                       capsys):
    def record_problems(count, seed):
        raise AssertionError("problems were recorded")

    monkeypatch.setattr(bench_command, "record_problems", record_problems)
    assert main(["bench", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and named in err and "internal error" not in err, err
