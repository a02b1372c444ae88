"""Traffic-light schedules and SPaT messages."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sim.lights import LightTiming, Phase, Road, RoadConfig, TrafficLight

TIMING = LightTiming()


def light(seed: int, index: int = 1) -> TrafficLight:
    return TrafficLight(index, 500.0 * index, TIMING, np.random.default_rng([seed, 1, index]))


@given(st.integers(0, 10_000))
@settings(max_examples=50)
def test_cycles_start_red_and_every_duration_is_drawn_from_its_range(seed):
    phases = light(seed).schedule(2000.0)
    assert phases[0][0] is Phase.RED and phases[0][1] <= 0.0 < phases[0][2] + phases[1][2] - phases[1][1] + 1e-9
    for i, (phase, start, end) in enumerate(phases):
        assert phase is (Phase.RED if i % 2 == 0 else Phase.GREEN)
        lo, hi = TIMING.red_s if phase is Phase.RED else TIMING.green_s
        assert lo <= end - start <= hi
        if i > 0:
            assert start == phases[i - 1][2]


@given(st.integers(0, 10_000))
@settings(max_examples=50)
def test_the_light_starts_at_a_point_inside_its_first_cycle(seed):
    (_, start, _), (_, _, first_cycle_end) = light(seed).schedule(0.0)[0], light(seed).schedule(100.0)[1]
    assert start <= 0.0 < first_cycle_end


@given(st.integers(0, 1000), st.floats(0.0, 1000.0))
@settings(max_examples=100)
def test_spat_agrees_with_the_schedule(seed, t):
    lt = light(seed)
    msg = lt.spat(t)
    assert msg.phase is lt.phase_at(t)
    assert msg.time_to_change_s > 0
    assert lt.phase_at(t + msg.time_to_change_s + 1e-9) is not msg.phase  # t + (switch - t) may round below it
    assert lt.phase_at(t + msg.time_to_change_s - 1e-6) is msg.phase
    d1, d2 = msg.next_durations_s
    after = t + msg.time_to_change_s
    assert lt.phase_at(after + d1 - 1e-6) is not msg.phase and lt.phase_at(after + d1 + 1e-6) is msg.phase
    assert lt.phase_at(after + d1 + d2 + 1e-6) is not msg.phase


@given(st.integers(0, 1000), st.floats(0.0, 600.0))
@settings(max_examples=100)
def test_announced_green_windows_are_green(seed, t):
    lt = light(seed)
    for window in lt.spat(t).green_windows():
        opens = max(window.opens_s, 0.0)
        closes = min(window.closes_s, opens + 10.0)
        for frac in (0.01, 0.5, 0.99):
            assert lt.phase_at(t + opens + frac * (closes - opens)) is Phase.GREEN


def test_schedule_does_not_depend_on_the_order_of_queries():
    a, b = light(3), light(3)
    times = np.linspace(0, 900, 50)
    forward = [a.phase_at(t) for t in times]
    b.spat(900.0)  # draw ahead first
    assert [b.phase_at(t) for t in times] == forward


def test_lights_of_one_road_have_independent_schedules_and_the_same_seed_gives_the_same_road():
    road, again, other = (Road(RoadConfig(), s, 5000.0) for s in (1, 1, 2))
    assert len(road.lights) == 10
    first = [lt.schedule(300.0) for lt in road.lights]
    assert first == [lt.schedule(300.0) for lt in again.lights]
    assert first != [lt.schedule(300.0) for lt in other.lights]
    assert len({tuple(s[0]) for s in first}) == len(first)


def test_next_light_counts_a_line_as_passed_once_reached():
    road = Road(RoadConfig(light_count=3), 0, 0.0)
    assert road.next_light(499.9).index == 1
    assert road.next_light(500.0).index == 2
    assert road.next_light(1500.0) is None
    assert [lt.index for lt in road.lights_crossed(400.0, 1000.0)] == [1, 2]


def test_bad_timing_is_rejected_with_the_field_named():
    with pytest.raises(ValueError, match="red_s"):
        LightTiming(red_s=(43.0, 37.0))


def _a_green_of_light_1(road: Road) -> tuple[float, float]:
    """(start, end) of the first green of the road's light 1 that starts after t = 0."""
    return next((start, end) for phase, start, end in road.lights[0].schedule(400.0)
                if phase is Phase.GREEN and start > 0)


def test_a_plan_looks_past_a_green_it_crosses_within_the_look_ahead_with_time_to_spare():
    road = Road(RoadConfig(light_count=3, timing=LightTiming(red_s=(30.0, 30.0), green_s=(20.0, 20.0))), 0, 0.0)
    start, end = _a_green_of_light_1(road)
    # 10 m before light 1's line at 10 m/s: there in 1 s, inside a 2 s look; 19 s of green left (>= 2 x 1 s)
    assert road.light_to_plan_for(490.0, 10.0, start + 1.0, 2.0).index == 2
    assert road.light_to_plan_for(490.0, 10.0, start + 1.0, 0.0).index == 1  # the paper's: the next light
    assert road.light_to_plan_for(470.0, 10.0, start + 1.0, 2.0).index == 1  # 3 s away: beyond the look
    assert road.light_to_plan_for(490.0, 10.0, end - 1.5, 2.0).index == 1  # 1.5 s of green left, < 2 x 1 s
    assert road.light_to_plan_for(490.0, 10.0, start - 1.0, 2.0).index == 1  # red
    assert road.light_to_plan_for(490.0, 0.0, start + 1.0, 2.0).index == 1  # standing


def test_the_last_light_is_planned_for_until_it_is_passed():
    road = Road(RoadConfig(light_count=1, timing=LightTiming(red_s=(30.0, 30.0), green_s=(20.0, 20.0))), 0, 0.0)
    start, _ = _a_green_of_light_1(road)
    assert road.light_to_plan_for(490.0, 10.0, start + 1.0, 2.0).index == 1
