"""The followable advice: the plan's speed preview, its tolerance band, and the cue with hysteresis."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sim.messages import Plan
from sim.validation import InvalidField
from study.lab.cue import CUE_BAND_MPS2, Cue, legacy_cue
from study.lab.preview import MIN_HALF_BAND_MPS, Preview, advice_preview
from study.recording.protocol import PREVIEW_RANGE_S

TIMES_S = 10.0 + 0.5 * np.arange(9)  # a plan made at t = 10 s over a 4 s horizon
SPEEDS_MPS = np.array([10.0, 11.0, 12.5, 13.0, 12.0, 11.0, 10.5, 10.0, 9.8])


def plan(speeds=SPEEDS_MPS, low=None, high=None) -> Plan:
    return Plan(TIMES_S, np.cumsum(speeds) * 0.5, np.asarray(speeds, float), np.zeros(len(speeds) - 1),
                speed_low_mps=low, speed_high_mps=high)


def test_the_marker_is_the_plans_speed_preview_s_after_now_interpolated_on_absolute_times():
    # 10.3 + 2.0 = 12.3 s lies 0.3 s into the 0.5 s from 12.0 s (12 m/s) to 12.5 s (11 m/s)
    assert advice_preview(plan(), now_s=10.3).speed_mps == pytest.approx(12.0 + 0.6 * (11.0 - 12.0))
    assert advice_preview(plan(), now_s=10.0, preview_s=1.5).speed_mps == pytest.approx(13.0)


@given(now_s=st.floats(9.0, 14.0), preview_s=st.floats(*PREVIEW_RANGE_S))
def test_the_marker_matches_an_independent_interpolation_of_the_plan(now_s, preview_s):
    expected = np.interp(now_s + preview_s, TIMES_S, SPEEDS_MPS)
    assert advice_preview(plan(), now_s, preview_s).speed_mps == pytest.approx(expected)


def test_beyond_the_plans_end_the_marker_holds_its_last_speed_and_never_goes_below_zero():
    assert advice_preview(plan(), now_s=13.5, preview_s=3.0).speed_mps == SPEEDS_MPS[-1]
    stopping = plan(np.linspace(2.0, -0.5, 9))  # a plan that undershoots zero
    assert advice_preview(stopping, now_s=13.0).speed_mps == 0.0
    assert advice_preview(stopping, now_s=13.0).band_low_mps == 0.0


@pytest.mark.parametrize("preview_s", [1.4, 3.1, 0.5])
def test_a_preview_outside_its_range_is_refused(preview_s):
    with pytest.raises(InvalidField, match="preview_s"):
        advice_preview(plan(), 10.0, preview_s)


@settings(max_examples=60)
@given(now_s=st.floats(9.0, 15.0), preview_s=st.floats(*PREVIEW_RANGE_S),
       below=st.lists(st.floats(0.0, 3.0), min_size=9, max_size=9),
       above=st.lists(st.floats(0.0, 3.0), min_size=9, max_size=9), spread=st.booleans())
def test_the_band_holds_the_marker_and_reaches_at_least_the_floor_either_side(now_s, preview_s, below, above,
                                                                              spread):
    p = plan(low=SPEEDS_MPS - below, high=SPEEDS_MPS + above) if spread else plan()
    view = advice_preview(p, now_s, preview_s)
    assert view.band_low_mps <= view.speed_mps - MIN_HALF_BAND_MPS + 1e-12
    assert view.band_high_mps >= view.speed_mps + MIN_HALF_BAND_MPS - 1e-12
    assert view.preview_s == preview_s


def test_without_a_spread_the_band_is_the_floor_either_side():
    view = advice_preview(plan(), now_s=10.0, preview_s=2.0)  # 12.0 s: 12 m/s
    assert (view.band_low_mps, view.band_high_mps) == pytest.approx((12.0 - MIN_HALF_BAND_MPS,
                                                                     12.0 + MIN_HALF_BAND_MPS))


def test_the_band_is_the_scenarios_spread_where_that_is_wider_than_the_floor():
    low, high = SPEEDS_MPS - 2.0, SPEEDS_MPS + 0.1  # wide below, narrower than the floor above
    low[4] = 9.0  # at 12.0 s: 3 m/s below the 12 m/s speed
    view = advice_preview(plan(low=low, high=high), now_s=10.5, preview_s=1.5)
    assert view.band_low_mps == pytest.approx(9.0)
    assert view.band_high_mps == pytest.approx(12.0 + MIN_HALF_BAND_MPS)
    halfway = advice_preview(plan(low=low, high=high), now_s=10.25, preview_s=1.5)  # 11.75 s
    assert halfway.band_low_mps == pytest.approx(np.interp(11.75, TIMES_S, low))


BAND = Preview(speed_mps=15.0, band_low_mps=14.0, band_high_mps=16.0, preview_s=2.0)
KMH = 1 / 3.6


def test_the_cue_says_accelerate_below_the_band_ease_off_above_it_and_hold_inside():
    assert Cue(min_hold_s=0.0).update(13.0, BAND, 0.0) == "accelerate"
    assert Cue(min_hold_s=0.0).update(17.0, BAND, 0.0) == "ease off"
    assert Cue(min_hold_s=0.0).update(15.2, BAND, 0.0) == "hold"
    assert Cue().update(15.0, None, 0.0) is None


def test_a_speed_wavering_at_the_bands_edge_does_not_make_the_cue_flicker():
    cue = Cue(hysteresis_kmh=1.0, min_hold_s=1.0)
    times = np.arange(0, 10, 1 / 60)
    speeds = 14.0 - 0.4 * KMH * np.cos(2 * np.pi * 1.3 * times)  # +-0.4 km/h around the lower edge
    shown = [cue.update(v, BAND, t) for v, t in zip(speeds, times)]
    assert set(shown) == {"accelerate"}
    # back more than the hysteresis inside the band: hold, and it stays when the speed wavers there
    shown = [cue.update(14.0 + 1.2 * KMH + 0.1 * KMH * np.sin(9 * t), BAND, 10 + t) for t in times]
    assert set(shown) == {"hold"}
    # from hold, only leaving the band itself switches it back
    assert cue.update(14.0 - 0.01, BAND, 25.0) == "accelerate"


def test_no_cue_replaces_another_sooner_than_the_minimum_hold():
    cue = Cue(hysteresis_kmh=1.0, min_hold_s=1.0)
    assert cue.update(13.0, BAND, 5.0) == "accelerate"
    assert cue.update(15.0, BAND, 5.5) == "accelerate"  # back in the middle of the band, too soon
    assert cue.update(17.0, BAND, 5.99) == "accelerate"
    assert cue.update(17.0, BAND, 6.0) == "ease off"
    assert cue.update(15.0, BAND, 6.5) == "ease off"
    assert cue.update(15.0, BAND, 7.0) == "hold"


def test_a_new_preview_after_none_shows_its_cue_at_once():
    cue = Cue(min_hold_s=1.0)
    assert cue.update(13.0, BAND, 0.0) == "accelerate"
    assert cue.update(13.0, None, 0.2) is None
    assert cue.update(17.0, BAND, 0.3) == "ease off"


@settings(max_examples=80)
@given(steps=st.lists(st.tuples(st.floats(12.0, 18.0), st.floats(0.0, 0.6), st.floats(-1.0, 1.0)),
                      min_size=2, max_size=80),
       min_hold_s=st.floats(0.0, 2.0), hysteresis_kmh=st.floats(0.0, 3.0))
def test_the_cue_never_changes_twice_within_the_minimum_hold(steps, min_hold_s, hysteresis_kmh):
    cue, t, changes, last = Cue(hysteresis_kmh, min_hold_s), 0.0, [], None
    for speed, dt, shift in steps:
        t += dt
        band = Preview(15.0 + shift, 14.0 + shift, 16.0 + shift, 2.0)  # the band moves with the plan
        shown = cue.update(speed, band, t)
        if last is not None and shown != last:
            changes.append(t)
        last = shown
    assert all(b - a >= min_hold_s for a, b in zip(changes, changes[1:]))


def test_the_legacy_cue_compares_the_applied_control_with_the_advice():
    assert CUE_BAND_MPS2 == 0.15
    assert legacy_cue(0.5, 0.3) == "ease off" and legacy_cue(0.1, 0.3) == "accelerate"
    assert legacy_cue(0.44, 0.3) == "hold" and legacy_cue(0.16, 0.3) == "hold"
    assert legacy_cue(0.0, None) is None
