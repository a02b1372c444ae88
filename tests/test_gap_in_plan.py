"""The car ahead inside the plan: a time gap kept at every step of the horizon (docs/design.md §8.1).

Checked on a hand-made lead, a car 30 m ahead at a steady 8 m/s while ours comes up at
15 m/s (the gap closes at 7 m/s, and the paper's plan lets it fall far below 1.4 s): the gaps of the plan are computed here from its positions and the lead's
constant-speed path, independently of the problem's own terms. And on a car standing
85 m ahead: the room left to stop behind it after a 1 s reaction (Gipps' rule, the
stopped-equivalent lead) is computed from the plan's states, with and without the rule in
the plan.
"""

import numpy as np
import pytest

from sim.messages import Observation, V2VMessage
from study.lab.planner import PlannerSpec, build_controller, set_up_planning

LEAD_AHEAD_M, LEAD_SPEED_MPS, OWN_SPEED_MPS = 30.0, 8.0, 15.0
TIME_GAP_S, MARGIN_M = 1.4, 4.0


def planned_gaps(settings: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """The bumper-to-bumper gaps and speeds of the plan of a passive lab controller behind the hand-made lead."""
    controller = build_controller(set_up_planning(PlannerSpec("paper-1", "passive", "paper-scenario-1", 1, settings)))
    length = controller.vehicle.length_m
    lead = V2VMessage(0, 0.0, 500.0 + LEAD_AHEAD_M + length, LEAD_SPEED_MPS)
    observation = Observation(vehicle=1, step=0, time_s=0.0, step_s=controller.step_s, position_m=500.0,
                              speed_mps=OWN_SPEED_MPS, spat=None, predecessor=lead, last_error_mps2=None)
    plan = controller.advise(observation).plan
    lead_positions = lead.position_m + LEAD_SPEED_MPS * plan.times_s  # the lead's path, at constant speed
    return lead_positions - plan.positions_m - length, plan.speeds_mps


def test_the_plan_keeps_the_time_gap_to_the_predicted_lead_at_every_step_of_its_horizon():
    gaps, speeds = planned_gaps((f"controller.mpc.weights.time_gap_s={TIME_GAP_S}",))
    wanted = MARGIN_M + TIME_GAP_S * speeds
    assert np.all(gaps >= wanted - 0.5), (gaps - wanted).round(2)  # soft: within half a metre


def test_without_the_time_gap_the_paper_plan_closes_in_on_the_lead():
    gaps, speeds = planned_gaps(())
    assert np.min(gaps - (MARGIN_M + TIME_GAP_S * speeds)) < -5.0


@pytest.mark.parametrize("value", ["-1", "nan"])
def test_a_time_gap_below_zero_or_not_a_number_is_refused(value):
    from study.errors import InputError
    with pytest.raises(InputError, match="time_gap_s"):
        build_controller(set_up_planning(PlannerSpec("paper-1", "passive", "paper-scenario-1", 1,
                                     (f"controller.mpc.weights.time_gap_s={value}",))))


STOPPED_AHEAD_M, REACTION_S, DECEL, MARGIN_STOP_M = 85.0, 1.0, 2.0, 3.0


def stopping_room(settings: tuple[str, ...]) -> np.ndarray:
    """Per planned state behind a car standing 85 m ahead (ours at 15 m/s): the room left once the car
    has stopped after a 1 s reaction at 2 m/s^2 (Gipps' rule, computed here from the plan's states)."""
    controller = build_controller(set_up_planning(PlannerSpec("paper-1", "passive", "paper-scenario-1", 1, settings)))
    length, dt = controller.vehicle.length_m, controller.step_s
    lead = V2VMessage(0, 0.0, 500.0 + STOPPED_AHEAD_M + length, 0.0)
    observation = Observation(vehicle=1, step=0, time_s=0.0, step_s=dt, position_m=500.0,
                              speed_mps=OWN_SPEED_MPS, spat=None, predecessor=lead, last_error_mps2=None)
    plan = controller.advise(observation).plan
    gaps = lead.position_m - plan.positions_m - length
    needed = plan.speeds_mps ** 2 / (2 * DECEL) + plan.speeds_mps * (dt / 2 + REACTION_S)
    return (gaps - MARGIN_STOP_M - needed)[1:]  # the states the plan chooses


def test_the_plan_can_stop_behind_a_stopped_car_at_every_step_with_the_stopped_equivalent_lead():
    room = stopping_room(("controller.mpc.weights.time_gap_s=2.0",
                          f"controller.mpc.weights.safe_stop_reaction_s={REACTION_S}"))
    assert np.all(room >= -0.5), room.round(2)  # soft: within half a metre


def test_a_time_gap_alone_comes_up_on_a_stopped_car_too_fast_to_stop_after_a_reaction():
    assert np.min(stopping_room(("controller.mpc.weights.time_gap_s=2.0",))) < -3.0
