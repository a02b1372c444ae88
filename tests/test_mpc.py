"""The MPC family: the shared problem, its bounds, the solvers, fallback and error models."""

from dataclasses import replace

import numpy as np
import pytest

from assist.error_models import ClairvoyantError, ExpectedError, FrozenError, NoError, TreeError, error_model_for
from assist.glosa import GlosaController
from assist.mpc_controller import MpcConfig, MpcController, ProblemLibrary
from assist.mpc_problem import MpcProblem, MpcWeights, ProblemData
from assist.scenario_tree import ScenarioTree, TreeConfig
from assist.smoothing import SmoothOps
from assist.solvers import IpoptSolver, SolveResult, SqpSolver
from assist.target import TargetSpeedConfig
from drivermodel.bins import ErrorBins
from drivermodel.chain import MarkovChain
from drivermodel.synthetic import PAPER_BINS_SCENARIO_1, PAPER_TRANSITION, MarkovDriver, PerfectDriver
from sim.episode import run_episode
from sim.messages import Observation
from sim.params import FuelParams, VehicleParams
from sim.vehicle import step
from sim.world import WorldConfig
from drivermodel.profile import load_profile
from study.episodes import build_controllers, build_drivers, run_scenario
from study.scenario import load_scenario, with_overrides
from tests.checks import assert_trajectory_obeys_the_paper

VEHICLE, FUEL = VehicleParams(), FuelParams()
BINS = ErrorBins(np.array(PAPER_BINS_SCENARIO_1))
CHAIN = MarkovChain(np.array(PAPER_TRANSITION))
M = 10


def problem_data(errors, weights, speed=12.0, target=15.0, leader=True, closed=False, line=200.0):
    t = np.arange(1, M + 1) * 0.5
    return ProblemData(position_m=0.0, speed_mps=speed, target_speed_mps=target,
                       leader_positions_m=30.0 + 12.0 * t if leader else None,
                       leader_speeds_mps=np.full(M, 12.0) if leader else None,
                       stop_line_m=line, closed_steps=np.full(M, closed), errors_mps2=np.atleast_2d(errors),
                       weights=np.asarray(weights, dtype=float), discount_per_step=0.2)


def solve(data, solver="sqp", capacity=None, smoothing=SmoothOps()):
    config = replace(MpcConfig(), smoothing=smoothing)
    k = data.errors_mps2.shape[0]
    cap = capacity or next(c for c in config.capacities if c >= k)
    problem, solver = ProblemLibrary.get(VEHICLE, FUEL, config, 0.5, cap, solver)
    lower, upper = problem.control_bounds(data.errors_mps2)
    return problem, solver.solve(problem.pack(data), lower, upper, np.zeros(M)), (lower, upper)


def exact_speeds(v0, controls):
    v, out = v0, []
    for u in controls:
        _, v = step(0.0, v, float(u), 0.5, VEHICLE)
        out.append(v)
    return np.array(out)


def test_bounds_on_applied_control_and_speed_hold_in_every_scenario():
    tree = ScenarioTree.sampled(MarkovChain(np.array(PAPER_TRANSITION)), 4, M, 50, 1e-4, np.random.default_rng(0))
    errors = tree.errors(BINS.values_mps2)
    # a target beyond v_max pushes every plan against the speed limit
    data = problem_data(errors, tree.weights, speed=19.6, target=30.0, leader=False)
    problem, result, (lower, upper) = solve(data)
    assert result.success
    u = result.controls_mps2
    assert np.all(u >= lower - 1e-9) and np.all(u <= upper + 1e-9)
    for omega in errors:
        applied = u + omega
        assert np.all(applied >= VEHICLE.u_min_mps2 - 1e-9) and np.all(applied <= VEHICLE.u_max_mps2 + 1e-9)
        assert exact_speeds(19.6, applied).max() <= VEHICLE.v_max_mps + 1e-3
    # the constraint is active: the plan keeps the fastest scenario just at v_max
    worst = max(exact_speeds(19.6, u + omega).max() for omega in errors)
    assert worst > VEHICLE.v_max_mps - 0.05
    assert exact_speeds(19.6, u).max() < VEHICLE.v_max_mps - 0.02  # the nominal plan keeps a margin for the errors


def test_padding_scenarios_with_zero_weight_does_not_change_the_optimum():
    errors = np.array([np.full(M, 0.15), np.full(M, -0.15)])
    data = problem_data(errors, [0.5, 0.5])
    _, small, _ = solve(data, capacity=8)
    _, large, _ = solve(data, capacity=24)
    np.testing.assert_allclose(small.controls_mps2, large.controls_mps2, atol=1e-6)
    assert small.objective == pytest.approx(large.objective, rel=1e-9)


@pytest.mark.parametrize("case", range(6))
def test_fast_solver_agrees_with_ipopt_on_a_smooth_problem(case):
    rng = np.random.default_rng(case)
    errors = rng.choice(BINS.values_mps2, size=(3, M))
    data = problem_data(errors, [0.5, 0.3, 0.2], speed=rng.uniform(5, 18), target=rng.uniform(8, 20),
                        leader=bool(case % 2), closed=case == 4, line=60.0)
    smooth = SmoothOps(zeta_width_mps2=0.3)
    problem, fast, _ = solve(data, "sqp", smoothing=smooth)
    _, ref, _ = solve(data, "ipopt", smoothing=smooth)
    assert fast.success and ref.success
    assert abs(fast.objective - ref.objective) <= 1e-6 * abs(ref.objective)


def test_the_standstill_restart_gets_a_standing_vehicle_moving():
    """From u = 0 at v = 0 the solver finds the "stay stopped" stationary point (docs/design.md §3.5)."""
    data = problem_data(np.zeros((1, M)), [1.0], speed=0.0, target=15.0, leader=False)
    _, stuck, _ = solve(data)
    assert stuck.controls_mps2[0] < 0.1
    controller = MpcController("passive", VEHICLE, FUEL, MpcConfig(), TargetSpeedConfig(), NoError(), BINS, 0.5,
                               GlosaController(VEHICLE))
    obs = Observation(vehicle=1, step=0, time_s=0.0, step_s=0.5, position_m=0.0, speed_mps=0.0, spat=None,
                      predecessor=None, last_error_mps2=None)
    assert controller.advise(obs).control_mps2 > 0.5


def test_the_stop_line_holds_the_plan_behind_a_red_light():
    _, result, _ = solve(problem_data(np.zeros((1, M)), [1.0], speed=10.0, target=0.0, leader=False,
                                      closed=True, line=25.0))
    s, v = 0.0, 10.0
    for u in result.controls_mps2:
        s, v = step(s, v, float(u), 0.5, VEHICLE)
    assert s <= 25.0 - 0.5


def test_one_zero_error_scenario_gives_exactly_the_ideal_advice():
    """An SMPC whose chain never leaves the zero bin plans like ideal/passive."""
    sticky = np.full((5, 5), 0.0)
    sticky[:, 2] = 1.0
    world = WorldConfig(duration_s=40.0)
    config = MpcConfig()

    def controllers(model_for):
        return [MpcController(k, world.vehicle, world.fuel, config, TargetSpeedConfig(), model_for(), BINS, 0.5,
                              GlosaController(world.vehicle)) for k in ("smpc", "smpc", "smpc")]

    smpc = run_episode(world, controllers(lambda: TreeError(MarkovChain(sticky), BINS, TreeConfig(),
                                                            np.random.default_rng(0))),
                       [PerfectDriver()] * 3, seed=2)
    ideal = run_episode(world, controllers(NoError), [PerfectDriver()] * 3, seed=2)
    assert (smpc.trajectory["scenarios"] == 1).all()
    np.testing.assert_allclose(smpc.trajectory["advised_control_mps2"], ideal.trajectory["advised_control_mps2"],
                               atol=1e-9)


class FailingSolver:
    def solve(self, params, lower, upper, start, speed_limits=None):
        return SolveResult(np.full(M, np.nan), np.nan, False, 0, "injected failure", 0.1)


def test_the_fallback_takes_over_on_an_injected_solver_failure(monkeypatch):
    world = WorldConfig(duration_s=60.0)
    real_get = ProblemLibrary.get
    calls = {"n": 0}

    def get(vehicle, fuel, config, step_s, capacity, solver):
        problem, real = real_get(vehicle, fuel, config, step_s, capacity, solver)
        calls["n"] += 1
        # the first 40 solves succeed, then every solver fails
        return (problem, real) if calls["n"] <= 40 else (problem, FailingSolver())

    monkeypatch.setattr(ProblemLibrary, "get", staticmethod(get))
    controllers = [MpcController("passive", world.vehicle, world.fuel, MpcConfig(), TargetSpeedConfig(), NoError(),
                                 BINS, 0.5, GlosaController(world.vehicle)) for _ in range(3)]
    result = run_episode(world, controllers, [PerfectDriver()] * 3, seed=0)
    fallbacks = result.trajectory["fallback"]
    assert fallbacks.sum() > 300 and not fallbacks.iloc[:12].any()
    assert result.events["event"].str.contains("injected failure").any()
    assert result.events["event"].str.contains("fallback: shifted previous plan").any()
    assert sum(m.fallbacks for m in result.vehicles) == fallbacks.sum()
    assert all(m.red_violations == 0 and m.collisions == 0 for m in result.vehicles)


def test_after_a_fallback_the_next_solve_starts_from_a_full_horizon(monkeypatch):
    real_get, calls, starts = ProblemLibrary.get, {"n": 0}, []

    class FailsForAFewCalls:
        def __init__(self, real):
            self.real = real

        def solve(self, params, lower, upper, start, speed_limits=None):
            starts.append(np.asarray(start).size)
            calls["n"] += 1
            if 7 <= calls["n"] <= 12:  # every solver of a few steps fails
                return SolveResult(np.full(M, np.nan), np.nan, False, 0, "injected failure", 0.1)
            return self.real.solve(params, lower, upper, start, speed_limits)

    monkeypatch.setattr(ProblemLibrary, "get", staticmethod(
        lambda *args: (lambda problem, real: (problem, FailsForAFewCalls(real)))(*real_get(*args))))
    world = WorldConfig(duration_s=10.0, fleet=replace(WorldConfig().fleet, initial_positions_m=(0.0,)))
    controller = MpcController("passive", world.vehicle, world.fuel, MpcConfig(), TargetSpeedConfig(), NoError(),
                               BINS, 0.5, GlosaController(world.vehicle))
    result = run_episode(world, [controller], [PerfectDriver()], seed=0)
    assert result.trajectory["fallback"].sum() >= 1 and not result.trajectory["fallback"].iloc[-1]
    assert set(starts) == {M}


def test_error_models_give_the_scenarios_their_controllers_assume():
    horizon = 4
    np.testing.assert_array_equal(NoError().scenarios(0, 3, horizon).errors_mps2, np.zeros((1, horizon)))
    frozen = FrozenError(BINS).scenarios(0, 4, horizon)
    np.testing.assert_array_equal(frozen.errors_mps2, np.full((1, horizon), 0.3))
    ce = ExpectedError(CHAIN, BINS).scenarios(0, 0, horizon).errors_mps2[0]
    q, w = np.array(PAPER_TRANSITION), BINS.values_mps2
    np.testing.assert_allclose(ce[0], q[0] @ w)
    np.testing.assert_allclose(ce[1], (q[0] @ q) @ w)
    driver = MarkovDriver(CHAIN, BINS, 50, np.random.default_rng(3))
    oracle = ClairvoyantError(driver).scenarios(7, 0, horizon).errors_mps2[0]
    np.testing.assert_array_equal(oracle, driver.errors_mps2[7:11])
    with pytest.raises(ValueError, match="oracle"):
        error_model_for("oracle", CHAIN, BINS, TreeConfig(), np.random.default_rng(0), driver=object())


def test_the_discount_applies_only_to_the_controllers_named():
    config = replace(MpcConfig(), discounted=("smpc",))
    make = lambda kind: MpcController(kind, VEHICLE, FUEL, config, TargetSpeedConfig(), NoError(), BINS, 0.5,
                                      GlosaController(VEHICLE))
    assert make("smpc").discount == 0.2 and make("passive").discount == 0.0


@pytest.mark.parametrize("controller", ["passive", "smpc"])
def test_mpc_trajectories_still_satisfy_eq1_and_eq2_exactly(controller):
    result = run_scenario(with_overrides(load_scenario("paper-2"), controller=controller, duration_s=40.0), seed=1)
    assert_trajectory_obeys_the_paper(result.trajectory)
    if controller == "smpc":
        assert result.trajectory["scenarios"].median() > 5
        assert result.trajectory["covered_probability"].between(0, 1).all()


def test_mpc_vehicles_never_get_stuck_and_stay_safe_over_400_s():
    result = run_scenario(with_overrides(load_scenario("paper-1"), controller="passive"), seed=5)
    for m in result.vehicles:
        assert m.distance_m >= 3000.0 and m.red_violations == 0 and m.collisions == 0


def test_ideal_means_a_driver_who_makes_no_error():
    result = run_scenario(with_overrides(load_scenario("paper-1"), controller="ideal", duration_s=20.0), seed=0)
    assert (result.trajectory["error_mps2"] == 0).all()
    assert with_overrides(load_scenario("paper-1"), controller="ideal").driver.kind == "perfect"


def test_the_reference_solver_is_ipopt_on_the_same_problem():
    problem = MpcProblem(VEHICLE, FUEL, MpcWeights(), SmoothOps(), M, 0.5, 1)
    assert isinstance(IpoptSolver(problem), IpoptSolver) and SqpSolver(problem).compiled is False


def test_an_smpc_that_learns_online_moves_its_model_towards_the_driver():
    """Planning with the paper's chain, facing a heavy-footed driver, it learns the driver's bias."""
    scenario = load_scenario("paper-1", ("driver.profile=\"heavy-footed\"",
                                         "controller.profile=\"paper-scenario-1\"",
                                         "controller.learning.enabled=true"))
    scenario = with_overrides(scenario, controller="ce", duration_s=120.0)
    drivers = build_drivers(scenario, seed=0)
    controllers = build_controllers(scenario, drivers, seed=0)
    run_episode(scenario.world, controllers, drivers, seed=0)
    heavy = load_profile("heavy-footed").chain.transition
    paper = load_profile("paper-scenario-1").chain.transition
    learned = controllers[0].estimator.transition
    values = BINS.values_mps2
    # the learned conditional mean error from the zero bin moves from the paper's towards the driver's
    assert abs(learned[2] @ values - heavy[2] @ values) < abs(paper[2] @ values - heavy[2] @ values) / 2
    assert controllers[0].error_model.chain.transition[2] @ values == pytest.approx(learned[2] @ values)


def test_the_safety_layer_keeps_late_reacting_drivers_off_the_car_ahead():
    unsafe = load_scenario("paper-1", ('driver.kind="human"',))
    safe = load_scenario("paper-1", ('driver.kind="human"', "controller.mpc.safety_filter=true",
                                     "controller.glosa.reaction_s=1.75"))
    without = run_scenario(with_overrides(unsafe, controller="passive", duration_s=200.0), seed=2)
    with_layer = run_scenario(with_overrides(safe, controller="passive", duration_s=200.0), seed=2)
    assert sum(m.collisions for m in without.vehicles) > 0  # the paper's gap term is too close for them
    assert sum(m.collisions for m in with_layer.vehicles) == 0
    assert with_layer.vehicles[0].filtered_steps == 0 and with_layer.vehicles[1].filtered_steps > 0
