"""Planning through the driver's response (delay, lag, gain), the advice-change penalty and the speed band."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from assist.error_models import FrozenError, NoError, TreeError
from assist.glosa import GlosaController
from assist.mpc_controller import MpcConfig, MpcController, ProblemLibrary, solve_with_rescue, speed_band
from assist.mpc_problem import MpcProblem, MpcWeights, ProblemData
from assist.scenario_tree import TreeConfig
from assist.smoothing import SmoothOps
from assist.target import TargetSpeedConfig
from drivermodel.bins import ErrorBins
from drivermodel.chain import MarkovChain
from drivermodel.estimation import DirichletPrior, TransitionEstimator
from drivermodel.synthetic import PAPER_BINS_SCENARIO_1, PAPER_TRANSITION
from sim.messages import DriverResponse, Observation
from sim.params import FuelParams, VehicleParams
from sim.validation import InvalidField
from sim.vehicle import step

VEHICLE, FUEL = VehicleParams(), FuelParams()
BINS = ErrorBins(np.array(PAPER_BINS_SCENARIO_1))
CHAIN = MarkovChain(np.array(PAPER_TRANSITION))
M, DT = 10, 0.5


def speed_step_data(lag=0.0, gain=1.0, lagged=0.0, previous=0.0, errors=None):
    """A free road whose target speed has just stepped up from 10 to 15 m/s."""
    errors = np.zeros((1, M)) if errors is None else np.atleast_2d(errors)
    return ProblemData(0.0, 10.0, 15.0, None, None, 1e4, np.zeros(M, dtype=bool), errors,
                       np.full(errors.shape[0], 1.0 / errors.shape[0]), 0.2, lag_factor=lag, gain=gain,
                       lagged_mps2=lagged, previous_advice_mps2=previous)


def plan(data, config=MpcConfig()):
    result, _, _ = solve_with_rescue(VEHICLE, FUEL, config, DT, data, [np.zeros(M)])
    assert result is not None and result.success
    return result.controls_mps2


def lagged_response(advice, lag, gain, lagged):
    """u^f = g y with y_j = a y_{j-1} + (1 - a) u_j, written out independently of the problem."""
    applied = []
    for u in advice:
        lagged = lag * lagged + (1.0 - lag) * u
        applied.append(gain * lagged)
    return np.array(applied)


def exact_speeds(v0, applied):
    v, out = v0, []
    for uf in applied:
        _, v = step(0.0, v, float(uf), DT, VEHICLE)
        out.append(v)
    return np.array(out)


def controller(kind="passive", model=None, config=MpcConfig(), estimator=None):
    return MpcController(kind, VEHICLE, FUEL, config, TargetSpeedConfig(), model or NoError(), BINS, DT,
                         GlosaController(VEHICLE), estimator)


def observation(k, speed=10.0, position=0.0, error=None, response=None):
    return Observation(vehicle=1, step=k, time_s=k * DT, step_s=DT, position_m=position, speed_mps=speed, spat=None,
                       predecessor=None, last_error_mps2=error, response=response)


def spy_on_roots(model):
    roots, scenarios = [], model.scenarios
    model.scenarios = lambda step_, root, horizon: roots.append(root) or scenarios(step_, root, horizon)
    return roots


def test_the_identity_response_is_the_papers_driver_and_bad_responses_are_refused():
    assert DriverResponse.identity() == DriverResponse(0, 0.0, 1.0, 0.0)
    for bad in ({"delay_steps": -1}, {"lag_factor": 1.0}, {"lag_factor": -0.1}, {"gain": 0.0}):
        with pytest.raises(InvalidField, match=next(iter(bad))):
            replace(DriverResponse.identity(), **bad)
    assert observation(0).response is None


def test_wide_personal_bins_leave_room_to_advise_because_each_scenario_saturates_as_the_vehicle_does():
    wide = np.array([-2.6, -1.3, 0.0, 1.3, 2.6])
    errors = np.random.default_rng(6).choice(wide, size=(8, M))
    problem = MpcProblem(VEHICLE, FUEL, MpcWeights(), SmoothOps(), M, DT, 8, with_response=True)
    robust_lower, robust_upper = problem.control_bounds(errors)
    assert np.any(robust_upper < 0)  # the paper's bounds: no scenario may exceed u_max, so no advice there may be > 0
    lower, upper = problem.control_bounds(errors, saturating=True)
    np.testing.assert_array_equal(upper, np.full(M, VEHICLE.u_max_mps2))
    np.testing.assert_array_equal(lower, np.full(M, VEHICLE.u_min_mps2))
    common = problem.pack(speed_step_data(errors=errors))[:problem.n_common]
    u = np.full(M, 1.5)
    for path in errors:
        _, speeds = problem.scenario(u, common, path)
        expected, v = [], 10.0
        for uf in np.clip(u + path, VEHICLE.u_min_mps2, VEHICLE.u_max_mps2):
            _, v = step(0.0, v, float(uf), DT, VEHICLE)
            expected.append(v)
        np.testing.assert_allclose(np.ravel(speeds), expected, rtol=1e-4, atol=1e-3)


def test_the_response_problem_without_lag_or_gain_has_the_papers_optimum():
    errors = np.random.default_rng(4).choice(BINS.values_mps2, size=(3, M))
    data = speed_step_data(errors=errors)
    config = MpcConfig()
    paper, paper_solver = ProblemLibrary.get(VEHICLE, FUEL, config, DT, 8, "ipopt")
    response, response_solver = ProblemLibrary.get(VEHICLE, FUEL, config, DT, 8, "ipopt", with_response=True)
    lower, upper = paper.control_bounds(errors)
    a = paper_solver.solve(paper.pack(data), lower, upper, np.zeros(M))
    b = response_solver.solve(response.pack(data), lower, upper, np.zeros(M))
    np.testing.assert_allclose(b.controls_mps2, a.controls_mps2, atol=1e-6)  # IPOPT's tolerance: the graphs differ
    assert b.objective == pytest.approx(a.objective, rel=1e-8)
    with pytest.raises(ValueError, match="with_response"):
        paper.pack(speed_step_data(lag=0.5))


def test_the_problems_speeds_are_the_lagged_advice_rolled_out_by_eq1():
    lag, gain, lagged = 0.6, 0.8, 0.5
    rng = np.random.default_rng(5)
    errors = rng.choice(BINS.values_mps2, size=(2, M))
    data = speed_step_data(lag, gain, lagged, errors=errors)
    problem = MpcProblem(VEHICLE, FUEL, MpcWeights(), SmoothOps(), M, DT, 2, with_response=True)
    common = problem.pack(data)[:problem.n_common]
    for advice in (rng.uniform(-1.0, 1.5, M), plan(data)):
        for omega in errors:
            _, speeds = problem.scenario(advice, common, omega)
            applied = np.clip(lagged_response(advice, lag, gain, lagged) + omega, VEHICLE.u_min_mps2,
                              VEHICLE.u_max_mps2)  # the vehicle's limits, which the problem holds too
            np.testing.assert_allclose(np.asarray(speeds).ravel(), exact_speeds(10.0, applied), atol=1e-4)


def test_the_bounds_keep_every_lagged_applied_control_in_the_vehicles_box():
    lag, gain = 0.7, 0.6
    errors = np.random.default_rng(6).choice(BINS.values_mps2, size=(4, M))
    problem = MpcProblem(VEHICLE, FUEL, MpcWeights(), SmoothOps(), M, DT, 4, with_response=True)
    lower, upper = problem.control_bounds(errors, (), lag, gain)
    rng = np.random.default_rng(7)
    for _ in range(200):
        advice = rng.uniform(lower, upper)
        lagged = rng.uniform(lower.min(), upper.max())  # a lagged advice the box allows
        applied = lagged_response(advice, lag, gain, lagged)[None, :] + errors
        assert applied.min() >= VEHICLE.u_min_mps2 - 1e-12 and applied.max() <= VEHICLE.u_max_mps2 + 1e-12


def test_a_laggy_drivers_plan_leads_the_advice_so_the_applied_control_reaches_the_target_sooner():
    lag = 0.6  # a lag time of about 1 s at 0.5 s steps
    instant, laggy = plan(speed_step_data()), plan(speed_step_data(lag=lag))
    assert laggy[3:5].min() > instant[3:5].max() - 1e-9  # it keeps pressing while the driver catches up
    assert np.all(laggy[6:9] < instant[6:9])  # and lets go before the driver overshoots
    aware = exact_speeds(10.0, lagged_response(laggy, lag, 1.0, 0.0))
    naive = exact_speeds(10.0, lagged_response(instant, lag, 1.0, 0.0))  # advice for an instant driver
    first_near = lambda speeds: int(np.argmax(speeds >= 13.5))
    assert aware.max() >= 13.5 and first_near(aware) < first_near(naive)


def test_a_delayed_driver_is_planned_for_with_the_advice_already_given():
    mpc, given, speed, lagged = controller(), [], 10.0, 0.0
    response = lambda: DriverResponse(2, 0.5, 0.9, lagged)
    for k in range(8):
        advice = mpc.advise(observation(k, speed, error=None if k == 0 else 0.0, response=response()))
        if k >= 2:
            np.testing.assert_array_equal(advice.plan.controls_mps2[:2], given[k - 2:k])
        assert advice.control_mps2 == advice.plan.controls_mps2[min(k, 2)]
        given.append(advice.control_mps2)
        lagged = 0.5 * lagged + 0.5 * (given[k - 2] if k >= 2 else 0.0)
        _, speed = step(0.0, speed, 0.9 * lagged, DT, VEHICLE)


def test_a_delay_beyond_the_horizon_leaves_the_plan_its_last_control():
    mpc, cruise = controller(), DriverResponse(0, 0.5, 1.0, 0.4)
    given = [mpc.advise(observation(k, 19.5, error=0.0, response=cruise)).control_mps2 for k in range(M)]
    late = mpc.advise(observation(M, 19.5, 0.0, response=replace(cruise, delay_steps=25)))
    assert not late.fallback
    np.testing.assert_array_equal(late.plan.controls_mps2[:M - 1], given[-(M - 1):])
    assert late.control_mps2 == late.plan.controls_mps2[M - 1]


def test_a_fallback_advises_the_shifted_plans_control_the_delayed_driver_will_act_on(monkeypatch):
    mpc = controller()
    first = mpc.advise(observation(0, response=DriverResponse(2, 0.5, 1.0, 0.0)))
    monkeypatch.setattr(mpc, "_solve", lambda data, speed: (None, 0.0, ["injected failure"]))
    obs = observation(1, 10.0, 5.0, 0.0, DriverResponse(2, 0.5, 1.0, 0.0))
    fallback = mpc.advise(obs)
    assert fallback.fallback
    expected = min(first.plan.controls_mps2[3], mpc.fallback.advise(obs).control_mps2)
    assert fallback.control_mps2 == pytest.approx(expected, abs=1e-12)


def test_with_a_response_the_measured_residual_is_read_in_the_bins_as_it_comes():
    model = NoError()
    roots = spy_on_roots(model)
    mpc = controller(model=model, config=replace(MpcConfig(), reaction_steps=2))
    for k in range(3):
        mpc.advise(observation(k, error=None if k == 0 else 0.0))
    mpc.advise(observation(3, error=0.3, response=DriverResponse(2, 0.4, 1.0, 0.2)))
    assert roots[-1] == BINS.bin_of(0.3) == 4  # not converted against the advice given two steps before


def test_a_penalty_on_changes_of_the_advice_smooths_the_plan():
    data = speed_step_data(lag=0.5, previous=-1.5)  # the driver was told to brake a moment ago
    smooth_config = replace(MpcConfig(), weights=replace(MpcWeights(), advice_change=5.0))
    changes = lambda advice: float(np.sum(np.diff(np.concatenate(([-1.5], advice))) ** 2))
    assert changes(plan(data, smooth_config)) < 0.5 * changes(plan(data))
    with pytest.raises(InvalidField, match="advice_change"):
        MpcWeights(advice_change=-1.0)


def test_one_scenario_gives_a_band_of_zero_width():
    advice = controller().advise(observation(0))
    np.testing.assert_array_equal(advice.plan.speed_low_mps, advice.plan.speeds_mps)
    np.testing.assert_array_equal(advice.plan.speed_high_mps, advice.plan.speeds_mps)


def test_a_scenario_trees_band_holds_the_expected_speed_and_widens_along_the_horizon():
    mpc = controller("smpc", TreeError(CHAIN, BINS, TreeConfig(), np.random.default_rng(0)))
    p = mpc.advise(observation(0)).plan
    p = mpc.advise(observation(1, p.speeds_mps[1], p.positions_m[1], error=0.15)).plan
    assert p.speed_low_mps[0] == p.speeds_mps[0] == p.speed_high_mps[0]  # now: the current speed
    assert np.all(p.speed_low_mps <= p.speeds_mps) and np.all(p.speeds_mps <= p.speed_high_mps)
    width = p.speed_high_mps - p.speed_low_mps
    assert width[-1] > width[1] > 0


def test_the_band_is_the_weighted_10_and_90_percent_quantiles():
    low, high = speed_band(np.array([[10.0], [11.0], [12.0], [13.0]]), np.array([0.05, 0.5, 0.3, 0.15]),
                           np.array([11.55]))
    assert (low[0], high[0]) == (11.0, 13.0)
    low, high = speed_band(np.array([[0.0], [10.0]]), np.array([0.05, 0.95]), np.array([9.5]))
    assert (low[0], high[0]) == (9.5, 10.0)  # widened to hold the expected speed


@settings(max_examples=50, deadline=None)
@given(st.integers(1, 12), st.integers(0, 2**32 - 1))
def test_the_band_lies_within_the_scenarios_and_holds_the_expected_speed(count, seed):
    rng = np.random.default_rng(seed)
    speeds, weights = rng.uniform(0.0, 20.0, (count, M)), rng.dirichlet(np.ones(count))
    expected = weights @ speeds
    low, high = speed_band(speeds, weights, expected)
    assert np.all(low <= expected) and np.all(expected <= high)
    assert np.all(low >= speeds.min(axis=0) - 1e-12) and np.all(high <= speeds.max(axis=0) + 1e-12)


def test_a_personal_driver_model_changes_the_bins_the_root_is_read_in():
    personal = ErrorBins(np.array([-1.0, -0.5, 0.0, 0.5, 1.0]))
    sticky = MarkovChain(np.full((5, 5), 0.05) + 0.75 * np.eye(5))
    model = TreeError(CHAIN, BINS, TreeConfig(method="most_probable"), np.random.default_rng(0))
    learner = TransitionEstimator(DirichletPrior.from_matrix(CHAIN.transition, 10.0, "paper"))
    mpc = controller("smpc", model, estimator=learner)
    roots = spy_on_roots(model)
    mpc.advise(observation(0))
    mpc.advise(observation(1, error=0.4))
    assert roots[-1] == 4  # 0.4 is beyond the paper's last bin, 0.3
    mpc.use_driver_model(personal, sticky)
    planned = mpc.advise(observation(2, error=0.4))
    assert roots[-1] == 3  # the personal bin of 0.5
    assert mpc.error_model.chain is sticky and mpc.estimator is None
    assert planned.scenarios >= 1
    with pytest.raises(InvalidField, match="chain"):
        mpc.use_driver_model(ErrorBins(np.array([-0.5, 0.0, 0.5])), sticky)


def test_the_frozen_controller_holds_the_error_in_its_new_bins():
    mpc = controller("frozen", FrozenError(BINS))
    mpc.use_driver_model(ErrorBins(np.array([-1.0, -0.5, 0.0, 0.5, 1.0])), None)
    scenarios = mpc.error_model.scenarios(0, 3, M)
    np.testing.assert_array_equal(scenarios.errors_mps2, np.full((1, M), 0.5))
