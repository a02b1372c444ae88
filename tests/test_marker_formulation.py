"""The drawn speed as the MPC's decision: the marker formulation (docs/design.md §11.7)."""

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from assist.mpc_problem import MpcProblem, MpcWeights, ProblemData
from assist.smoothing import SmoothOps
from assist.solvers import make_solver
from sim.messages import DriverResponse, Observation, V2VMessage
from sim.params import FuelParams, VehicleParams
from sim.vehicle import resistance_mps2
from study.lab.planner import PlannerSpec, build_controller, set_up_planning

VEHICLE, FUEL, HORIZON, STEP_S = VehicleParams(), FuelParams(), 10, 0.5
LAB = ('controller.mpc.tree.method="most_probable"', "controller.mpc.tree.k=16",
       "controller.mpc.safety_filter=true", "controller.mpc.weights.time_gap_s=2.0",
       "controller.mpc.weights.safe_stop_reaction_s=1.0", "controller.mpc.marker_tracking_s=2.0")


def cruising(errors=np.zeros((1, HORIZON)), weights=np.ones(1), **response) -> ProblemData:
    return ProblemData(100.0, 12.0, 15.0, None, None, 1e4, np.zeros(HORIZON, bool), errors, weights, 0.2,
                       driver_response=True, previous_advice_mps2=12.0, **response)


def solved(problem: MpcProblem, data: ProblemData, start: np.ndarray, **bounds):
    lower, upper = problem.control_bounds(data.errors_mps2, data.committed_mps2, saturating=True, **bounds)
    return make_solver("ipopt", problem).solve(problem.pack(data), lower, upper, start, problem.speed_limits())


def test_the_marker_formulation_of_a_dead_beat_tracker_is_the_acceleration_problem_in_other_variables():
    """One scenario, no errors, no delay, lag or gain, and a tracker that closes the gap in one step:
    the markers are the speeds after each step, and the controls they imply are the same plan's."""
    weights = MpcWeights()  # no advice-change term: the two price different things
    acceleration = MpcProblem(VEHICLE, FUEL, weights, SmoothOps(), HORIZON, STEP_S, 1, with_response=True)
    markers = MpcProblem(VEHICLE, FUEL, weights, SmoothOps(), HORIZON, STEP_S, 1, tracking_s=STEP_S)
    data = cruising()
    planned = solved(acceleration, data, np.zeros(HORIZON))
    drawn = solved(markers, data, np.full(HORIZON, 12.0))
    assert planned.success and drawn.success
    speeds = np.concatenate(([12.0], planned.speeds_mps[0]))
    np.testing.assert_allclose(drawn.controls_mps2, speeds[1:], atol=1e-4)
    implied = resistance_mps2(speeds[:-1], VEHICLE) + (drawn.controls_mps2 - speeds[:-1]) / STEP_S
    np.testing.assert_allclose(implied, planned.controls_mps2, atol=2e-4)
    assert drawn.objective == pytest.approx(planned.objective, rel=1e-5)


def test_the_passive_markers_are_feasible_under_a_participants_model_and_the_personal_plan_is_no_worse():
    """The passive plan (nominal tracker, no errors) drawn to a participant with a delay, a lag, a gain
    and sixteen error paths: feasible as it is, and the plan for that participant costs no more."""
    rng = np.random.default_rng(4)
    errors, weights = rng.normal(0.0, 0.4, (16, HORIZON)), np.full(16, 1 / 16)
    nominal = MpcProblem(VEHICLE, FUEL, MpcWeights(advice_change=1.0), SmoothOps(), HORIZON, STEP_S, 1,
                         tracking_s=2.0)
    passive = solved(nominal, cruising(), np.full(HORIZON, 12.0))
    personal = MpcProblem(VEHICLE, FUEL, MpcWeights(advice_change=1.0), SmoothOps(), HORIZON, STEP_S, 16,
                          tracking_s=2.0, tracking_delay_steps=1)
    data = cruising(errors, weights, committed_mps2=np.array([0.3]), lag_factor=0.6, gain=0.8)
    lower, upper = personal.control_bounds(errors, data.committed_mps2)
    passive_drawn = np.concatenate(([0.3], passive.controls_mps2[:-1]))  # the same markers, one step later
    assert np.all((lower <= passive_drawn) & (passive_drawn <= upper))
    assert np.all(np.isinf(personal.speed_limits()))  # no constraint beyond the markers' bounds
    cost_of_passive = _cost(personal, data, passive_drawn)
    plan = solved(personal, data, passive_drawn)
    assert plan.success and plan.objective <= cost_of_passive + 1e-6


def _cost(problem: MpcProblem, data: ProblemData, x: np.ndarray) -> float:
    """The problem's objective at ``x``, evaluated from its NLP."""
    nlp = problem.nlp()
    return float(ca.Function("f", [nlp["x"], nlp["p"]], [nlp["f"]])(x, problem.pack(data)))


def test_the_marker_problem_refuses_committed_commands_it_was_not_built_for():
    problem = MpcProblem(VEHICLE, FUEL, MpcWeights(), SmoothOps(), HORIZON, STEP_S, 1, tracking_s=2.0,
                         tracking_delay_steps=1)
    with pytest.raises(ValueError, match="1 committed"):
        problem.pack(cruising())


@settings(max_examples=50, deadline=None)
@given(marker=st.floats(0.0, 25.0), speed=st.floats(0.0, 25.0))
def test_the_command_of_a_marker_and_the_marker_of_that_command_agree(marker, speed):
    controller = build_controller(set_up_planning(PlannerSpec("paper-1", "passive", "paper-scenario-1", 1, LAB)))
    assert controller.marker_for(controller.command_for(marker, speed), speed) == pytest.approx(marker, abs=1e-9)


def observation(speed_mps: float, lead: V2VMessage | None = None, response=None) -> Observation:
    return Observation(vehicle=1, step=0, time_s=0.0, step_s=STEP_S, position_m=500.0, speed_mps=speed_mps, spat=None,
                       predecessor=lead, last_error_mps2=None, response=response)


@pytest.mark.parametrize("condition", ["passive", "paper-smpc"])
def test_a_planned_advice_draws_the_plans_markers_and_advises_the_command_of_the_first(condition):
    controller = build_controller(set_up_planning(PlannerSpec("paper-1", condition, "paper-scenario-1", 1, LAB)))
    advice = controller.advise(observation(12.0))
    markers = advice.plan.advised_speeds_mps
    assert markers.size == advice.plan.times_s.size and np.all((0 <= markers) & (markers <= VEHICLE.v_max_mps))
    assert controller.marker_for(advice.control_mps2, 12.0) == pytest.approx(markers[0], abs=1e-9)
    assert advice.plan.controls_mps2[0] == pytest.approx(advice.control_mps2, abs=1e-9)


def test_a_delayed_participants_plan_commits_the_commands_already_given():
    controller = build_controller(set_up_planning(PlannerSpec("paper-1", "personalised", "paper-scenario-1", 1, LAB)))
    late = DriverResponse(1, 0.5, 1.0, 0.0)
    first = controller.advise(observation(12.0, response=late))
    second = controller.advise(observation(12.0, response=late))
    assert second.plan.controls_mps2[0] == pytest.approx(first.control_mps2, abs=1e-9)


@pytest.mark.parametrize("ahead_m", [40.0, 45.0, 60.0])
def test_behind_a_stopped_car_the_planned_advice_keeps_within_the_safe_speeds_cap(ahead_m):
    controller = build_controller(set_up_planning(PlannerSpec("paper-1", "passive", "paper-scenario-1", 1, LAB)))
    stopped = V2VMessage(0, 0.0, 500.0 + ahead_m + VEHICLE.length_m, 0.0)
    advice = controller.advise(observation(12.0, lead=stopped))
    cap = controller.fallback.following_cap_mps2(observation(12.0, lead=stopped), safe_only=True)
    assert not advice.fallback and advice.control_mps2 <= cap + 1e-6
    assert advice.plan.advised_speeds_mps[0] <= controller.marker_for(cap, 12.0) + 1e-6


def test_the_cap_is_the_first_free_markers_upper_bound_and_the_committed_commands_are_fixed():
    problem = MpcProblem(VEHICLE, FUEL, MpcWeights(), SmoothOps(), HORIZON, STEP_S, 1, tracking_s=2.0,
                         tracking_delay_steps=2)
    lower, upper = problem.control_bounds(np.zeros((1, HORIZON)), np.array([0.4, -0.2]), first_marker_cap_mps=9.5)
    np.testing.assert_array_equal(lower[:2], [0.4, -0.2])
    np.testing.assert_array_equal(upper[:2], [0.4, -0.2])
    assert upper[2] == 9.5 and np.all(upper[3:] == VEHICLE.v_max_mps) and np.all(lower[2:] == 0.0)
