"""Eq. 4: the target speed that reaches the next stop line inside a green window."""

import math

import pytest
from hypothesis import assume, given, strategies as st

from assist.target import TargetSpeedConfig, earliest_arrival_s, latest_arrival_s, target_speed
from sim.lights import GreenWindow, Phase, SpatMessage
from study.lab.planner import PlannerSpec, planner_scenario
from study.lab.protocol import load_protocol

V_MIN, V_MAX = 0.0, 20.0
CONFIG = TargetSpeedConfig()


def spat(phase: Phase, remaining: float, d1: float, d2: float) -> SpatMessage:
    return SpatMessage(light=1, stop_line_m=500.0, phase=phase, time_to_change_s=remaining, next_durations_s=(d1, d2))


spats = st.builds(spat, st.sampled_from(list(Phase)), st.floats(0.01, 43.0), st.floats(12.0, 43.0),
                  st.floats(12.0, 43.0))


@given(st.floats(0.0, 600.0), st.floats(0.0, 22.0), spats)
def test_target_speed_stays_within_the_speed_limits(distance, speed, message):
    target = target_speed(distance, speed, message.green_windows(), V_MIN, V_MAX)
    assert V_MIN <= target.speed_mps <= V_MAX


def reachable(distance, speed, message, margin):
    """Independent check: can some achievable arrival time fall inside a window shrunk by ``margin``?"""
    earliest = earliest_arrival_s(distance, speed, V_MAX, CONFIG.accel_mps2)
    latest = latest_arrival_s(distance, speed, CONFIG.decel_mps2)
    for w in message.green_windows():
        lo = w.opens_s + margin if w.opens_s > 0 else 0.0
        hi = w.closes_s - margin
        if max(lo, earliest) <= min(hi, latest):
            return True
    return False


@given(st.floats(1.0, 600.0), st.floats(0.0, 20.0), spats)
def test_driving_at_the_target_reaches_the_line_inside_the_chosen_green_window(distance, speed, message):
    target = target_speed(distance, speed, message.green_windows(), V_MIN, V_MAX)
    assume(target.window is not None)
    arrival = distance / target.speed_mps
    assert target.window.opens_s - 1e-9 <= arrival <= target.window.closes_s + 1e-9
    if reachable(distance, speed, message, CONFIG.margin_s):  # then with the safety margin too
        if target.window.opens_s > 0:
            assert arrival >= target.window.opens_s + CONFIG.margin_s - 1e-9
        assert arrival <= target.window.closes_s - CONFIG.margin_s + 1e-9


@given(st.floats(1.0, 600.0), st.floats(0.0, 20.0), spats)
def test_a_window_is_chosen_whenever_one_is_kinematically_reachable(distance, speed, message):
    target = target_speed(distance, speed, message.green_windows(), V_MIN, V_MAX)
    assert (target.window is not None) == reachable(distance, speed, message, 0.0)


def test_a_vehicle_that_cannot_stop_goes_for_a_green_it_can_make_only_without_the_margin():
    # 58 m at 19.8 m/s needs 2.93 s; 3.9 s of green are left, less than that plus the 1 s margin,
    # and stopping would need about 65 m
    target = target_speed(58.0, 19.8, spat(Phase.GREEN, 3.9, 40.0, 15.0).green_windows(), V_MIN, V_MAX)
    assert target.crosses_now and target.speed_mps == V_MAX


def test_target_is_v_max_when_the_current_green_can_still_be_made():
    target = target_speed(100.0, 15.0, spat(Phase.GREEN, 10.0, 40.0, 15.0).green_windows(), V_MIN, V_MAX)
    assert target.speed_mps == V_MAX and target.crosses_now


def test_target_speed_waits_for_next_green_when_current_is_unreachable():
    # 300 m with 5 s of green left cannot be made; the next green opens in 5 + 40 = 45 s
    target = target_speed(300.0, 15.0, spat(Phase.GREEN, 5.0, 40.0, 15.0).green_windows(), V_MIN, V_MAX)
    assert not target.crosses_now
    assert target.speed_mps == pytest.approx(300.0 / (45.0 + CONFIG.margin_s))


def test_target_arrives_as_the_green_opens_when_red():
    target = target_speed(200.0, 10.0, spat(Phase.RED, 20.0, 15.0, 40.0).green_windows(), V_MIN, V_MAX)
    assert target.speed_mps == pytest.approx(200.0 / 21.0)


def test_target_is_v_max_when_the_green_opens_before_the_vehicle_could_get_there():
    target = target_speed(300.0, 20.0, spat(Phase.RED, 3.0, 15.0, 40.0).green_windows(), V_MIN, V_MAX)
    assert target.speed_mps == V_MAX


def test_target_is_zero_at_the_line_while_red():
    target = target_speed(0.0, 0.0, spat(Phase.RED, 20.0, 15.0, 40.0).green_windows(), V_MIN, V_MAX)
    assert target.speed_mps == 0.0


def test_no_window_is_reachable_when_the_vehicle_can_neither_stop_nor_make_the_green():
    # 20 m/s, 10 m before a line that turns red in 0.2 s: cannot stop (needs 80 m) nor cross in time
    target = target_speed(10.0, 20.0, spat(Phase.GREEN, 0.2, 40.0, 15.0).green_windows(), V_MIN, V_MAX)
    assert target.window is None and target.speed_mps == V_MIN


def test_earliest_arrival_accelerates_then_cruises():
    # from 10 m/s at 1.5 m/s^2: 6.667 s and 100 m to reach 20 m/s, then 100 m at 20 m/s
    assert earliest_arrival_s(200.0, 10.0, 20.0, 1.5) == pytest.approx(20 / 3 + 5.0)
    assert latest_arrival_s(100.0, 10.0, 2.5) == math.inf
    # 20 m/s, 40 m, 2.5 m/s^2: cannot stop (needs 80 m); 40 = 20 t - 1.25 t^2
    assert latest_arrival_s(40.0, 20.0, 2.5) == pytest.approx((20 - math.sqrt(400 - 200)) / 2.5)


def test_green_windows_of_a_red_light_end_open():
    windows = spat(Phase.RED, 10.0, 15.0, 40.0).green_windows()
    assert windows == (GreenWindow(10.0, 25.0), GreenWindow(65.0, math.inf))


def test_the_default_protocol_judges_a_green_window_at_the_acceleration_a_person_pulls_away_with():
    """300 m from the line at 10 m/s, a green from 10 to 18 s (11 to 17 s inside the margin):
    accelerating at 1.5 m/s^2 to 20 m/s arrives at 6.67 + 200 / 20 = 16.67 s, in time; at
    1.0 m/s^2 at 10 + 150 / 20 = 17.5 s, too late, so the target waits for the next green
    (opening at 40 s, 43 with the lab's 3 s opening margin): 300 / 43 m/s."""
    protocol = load_protocol(None)
    block = protocol.blocks[0]
    planned = planner_scenario(PlannerSpec(block.scenario, block.condition, protocol.population_profile,
                                           block.seed, protocol.planner_settings))
    windows = (GreenWindow(10.0, 18.0), GreenWindow(40.0, 60.0))
    paper = target_speed(300.0, 10.0, windows, 0.0, 20.0, TargetSpeedConfig())
    lab = target_speed(300.0, 10.0, windows, 0.0, 20.0, planned.controller.target)
    assert paper.window == windows[0] and paper.speed_mps == pytest.approx(20.0)
    assert lab.window == windows[1] and lab.speed_mps == pytest.approx(300.0 / 43.0)


def test_the_opening_margin_sets_how_long_after_a_green_opens_the_target_arrives():
    """300 m from the line at 10 m/s, a red with the green from 20 to 40 s: with the paper's 1 s
    margin the target arrives at 21 s (300 / 21 m/s); with a 3 s opening margin at 23 s
    (300 / 23 m/s). The closing end keeps margin_s: a green closing at 40 s is still made at
    1.5 m/s^2 (6.67 + 200 / 20 = 16.67 s <= 39 s)."""
    windows = (GreenWindow(20.0, 40.0), GreenWindow(80.0, math.inf))
    paper = target_speed(300.0, 10.0, windows, 0.0, 20.0, TargetSpeedConfig())
    lab = target_speed(300.0, 10.0, windows, 0.0, 20.0, TargetSpeedConfig(opening_margin_s=3.0))
    assert paper.window == lab.window == windows[0]
    assert paper.speed_mps == pytest.approx(300.0 / 21.0) and lab.speed_mps == pytest.approx(300.0 / 23.0)


def test_the_opening_margin_is_dropped_with_the_closing_one_for_a_green_made_only_without_them():
    """20 m/s, 60 m from the line, a red turning green in 2 s: the car cannot stop at 2.5 m/s^2
    (80 m) and arrives within 60 / 20 = 3 s at the latest ... (20 - sqrt(400 - 300)) / 2.5 = 4 s;
    a 3 s opening margin (5 s) is out of reach, the green itself (2 s) is not."""
    windows = (GreenWindow(2.0, 20.0), GreenWindow(60.0, math.inf))
    target = target_speed(60.0, 20.0, windows, 0.0, 20.0, TargetSpeedConfig(opening_margin_s=3.0))
    assert target.window == windows[0] and target.speed_mps == pytest.approx(20.0)


def test_a_negative_opening_margin_is_refused_with_the_field_named():
    with pytest.raises(ValueError, match="opening_margin_s"):
        TargetSpeedConfig(opening_margin_s=-1.0)
