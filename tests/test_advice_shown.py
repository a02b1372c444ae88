"""What the HUD shows of the advice: the followable marker says what is advised (docs/design.md §11.5)."""

import dataclasses

import numpy as np
import pytest

from sim.messages import Plan
from sim.params import VehicleParams
from sim.vehicle import resistance_mps2
from study.lab.advice_shown import AdviceShown, lowered_by_cap

VEHICLE = VehicleParams()


def cruising_plan(now_s: float, speed_mps: float) -> Plan:
    times = now_s + 0.5 * np.arange(11)
    speeds = np.full(11, speed_mps)
    return Plan(times, speed_mps * (times - now_s), speeds, np.zeros(10))


def test_the_followable_marker_is_the_plans_speed_ahead_when_the_advice_is_the_plans():
    shown = AdviceShown("followable", 2.0, VEHICLE, 0.5).begin_step(0.2, cruising_plan(10.0, 15.0), 15.0, 10.0)
    assert shown.speed_mps == pytest.approx(15.0)
    assert shown.band_low_mps < 15.0 < shown.band_high_mps


def test_an_advice_the_safety_layer_capped_shows_the_plan_lowered_by_what_the_cap_takes_away_this_step():
    plan = cruising_plan(10.0, 15.0)  # the plan cruises, but the car ahead is too close: the cap cuts 1.6 m/s^2
    shown = AdviceShown("followable", 2.0, VEHICLE, 0.5).begin_step(-1.6, plan, 15.0, 10.0, cap_cut_mps2=1.6)
    assert shown.speed_mps == pytest.approx(15.0 - 0.5 * 1.6)  # the speed lost in the capped step, kept after it
    assert shown.band_low_mps <= shown.speed_mps <= shown.band_high_mps


def test_a_cap_lowers_the_plan_linearly_within_the_step_and_by_all_of_it_after():
    plan = cruising_plan(0.0, 10.0)
    lowered = lowered_by_cap(plan, 0.0, 2.0, 0.5)
    np.testing.assert_allclose(lowered.speeds_mps, np.r_[10.0, np.full(10, 9.0)])
    np.testing.assert_allclose(lowered_by_cap(plan, 0.25, 2.0, 0.5).speeds_mps[:3], [10.0, 9.5, 9.0])


def test_the_legacy_marker_is_the_speed_one_step_ahead_without_a_band():
    shown = AdviceShown("legacy", 2.0, VEHICLE, 0.5).begin_step(1.0, cruising_plan(0.0, 10.0), 10.0, 0.0)
    assert shown.speed_mps == pytest.approx(10.0 + 0.5 * (1.0 - resistance_mps2(10.0, VEHICLE)))
    assert shown.band_low_mps is None and shown.preview_s is None


def band_cue(speed_mps: float, applied_mps2: float, mode: str = "followable") -> tuple[str, float, float]:
    """The band's cue over a plan cruising at 15 m/s (whose markers, for the planned advice,
    are 15 m/s too), and the band it was judged against."""
    advice = AdviceShown(mode, 2.0, VEHICLE, 0.5)
    plan = dataclasses.replace(cruising_plan(0.0, 15.0), advised_speeds_mps=np.full(11, 15.0))
    shown = advice.begin_step(0.2, plan, speed_mps, 0.0)
    return advice.cue_at(shown, speed_mps, applied_mps2, 0.0), shown.band_low_mps, shown.band_high_mps


@pytest.mark.parametrize("mode", ["followable", "planned"])
def test_the_cue_says_ease_off_below_the_band_when_the_applied_control_overshoots_it_by_the_markers_time(mode):
    _, low, high = band_cue(15.0, 0.0, mode)
    speed = low - 0.3
    heading = high + 0.2  # where holding the control takes the car 2 s on, the marker's time
    overshooting = (heading - speed) / 2.0 + resistance_mps2(speed, VEHICLE)
    assert band_cue(speed, overshooting, mode)[0] == "ease off"
    coasting = resistance_mps2(speed, VEHICLE)  # the same speed, holding it: below the band then too
    assert band_cue(speed, coasting, mode)[0] == "accelerate"


@pytest.mark.parametrize("mode", ["followable", "planned"])
def test_the_cue_says_accelerate_inside_the_band_when_the_car_falls_through_it(mode):
    _, low, _ = band_cue(15.0, 0.0, mode)
    holding = resistance_mps2(15.0, VEHICLE)
    assert band_cue(15.0, holding, mode)[0] == "hold"
    falling = holding - (15.0 - low + 0.2) / 2.0  # below the band 2 s on
    assert band_cue(15.0, falling, mode)[0] == "accelerate"


def test_the_legacy_cue_still_compares_the_applied_control_with_the_advice():
    advice = AdviceShown("legacy", 2.0, VEHICLE, 0.5)
    shown = advice.begin_step(1.0, cruising_plan(0.0, 10.0), 10.0, 0.0)
    assert advice.cue_at(shown, 10.0, 0.5, 0.0) == "accelerate"
    assert advice.cue_at(shown, 10.0, 1.5, 0.0) == "ease off"


def test_above_the_band_the_cue_says_ease_off_where_coasting_is_enough_and_brake_where_it_is_not():
    _, _, high = band_cue(15.0, 0.0)
    lost_coasting = lambda v: 2.0 * resistance_mps2(v, VEHICLE)  # the engine's drag alone, to the marker's time
    near = high + 0.5 * lost_coasting(high)  # coasting brings it back inside the band
    far = high + 2.0 * lost_coasting(high)  # coasting leaves it above the band
    assert near - lost_coasting(near) <= high < far - lost_coasting(far)
    throttle = 0.5
    assert band_cue(near, throttle)[0] == "ease off"
    assert band_cue(far, throttle)[0] == "brake"
    assert band_cue(far, 0.0)[0] == "brake"  # already coasting, and still too fast by then


def test_the_legacy_cue_says_brake_only_where_the_advice_itself_brakes():
    advice = AdviceShown("legacy", 2.0, VEHICLE, 0.5)
    shown = advice.begin_step(-0.5, cruising_plan(0.0, 10.0), 10.0, 0.0)
    assert advice.cue_at(shown, 10.0, 0.0, 0.0) == "brake"
    shown = advice.begin_step(-0.1, cruising_plan(0.0, 10.0), 10.0, 0.0)  # within the drag: lift off
    assert advice.cue_at(shown, 10.0, 0.2, 0.0) == "ease off"


@pytest.mark.parametrize("share", [0.25, 0.6, 1.0])
def test_a_share_draws_the_followable_marker_that_share_of_the_way_from_the_needle_with_its_band(share):
    plan = cruising_plan(0.0, 15.0)  # the plan's speed 2 s on: 15 m/s
    full = AdviceShown("followable", 2.0, VEHICLE, 0.5).begin_step(0.0, plan, 12.0, 0.0)
    shown = AdviceShown("followable", 2.0, VEHICLE, 0.5, share=share).begin_step(0.0, plan, 12.0, 0.0)
    assert shown.speed_mps == pytest.approx(12.0 + share * 3.0)
    moved = shown.speed_mps - full.speed_mps
    assert (shown.band_low_mps, shown.band_high_mps) == pytest.approx((full.band_low_mps + moved,
                                                                        full.band_high_mps + moved))


def test_a_share_moves_with_the_needle_and_leaves_a_car_on_the_plan_inside_the_band():
    advice = AdviceShown("followable", 2.0, VEHICLE, 0.5, share=0.5)
    advice.begin_step(0.0, cruising_plan(0.0, 15.0), 15.0, 0.0)
    for speed in (10.0, 15.0, 18.0):
        shown = advice.at(0.25, speed)
        assert shown.speed_mps == pytest.approx(speed + 0.5 * (15.0 - speed))
    assert advice.at(0.25, 15.0).band_low_mps < 15.0 < advice.at(0.25, 15.0).band_high_mps


def test_the_legacy_marker_ignores_the_share():
    plain = AdviceShown("legacy", 2.0, VEHICLE, 0.5).begin_step(1.0, cruising_plan(0.0, 10.0), 10.0, 0.0)
    shared = AdviceShown("legacy", 2.0, VEHICLE, 0.5, share=0.5).begin_step(1.0, cruising_plan(0.0, 10.0), 10.0, 0.0)
    assert shared == plain


@pytest.mark.parametrize("share", [0.0, -0.5, 1.5])
def test_a_share_outside_zero_to_one_is_refused(share):
    with pytest.raises(ValueError, match="share"):
        AdviceShown("followable", 2.0, VEHICLE, 0.5, share=share)
