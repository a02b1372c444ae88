"""Synthetic HUD participants: they perceive only the HUD as drawn, late, and act through the
keyboard or pedals a person uses (docs/design.md §11.1)."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sim.params import VehicleParams
from sim.vehicle import clip_control, step as vehicle_step
from study.cli import main
from study.lab.display import Display
from study.lab.inputs import FrameInput, KeyboardInput, SyntheticInput, applied_control, pedals_for
from study.lab.participants import (KEYBOARD_RANGES, PARTICIPANT_KINDS, PEDAL_RANGES, KeyboardParticipant,
                                    KeyboardParticipantParams, PedalParticipant, PedalParticipantParams,
                                    make_participant)

VEHICLE = VehicleParams()
FRAME_S = 1 / 60
HUD_DRIVERS = [("keyboard", "ramp"), ("keyboard", "lever"), ("pedal", "ramp")]
numbers = st.integers(min_value=0, max_value=10_000)


def drawn(speed_mps, advised_kmh=None, half_band_kmh=3, light=None, pedals=None) -> Display:
    """The HUD as drawn: whole km/h, whole metres, whole seconds; a cue from the band.

    ``light`` is (phase, seconds to its switch, metres to its stop line) or None.
    """
    speed_kmh = round(speed_mps * 3.6)
    cue = band = None
    if advised_kmh is not None:
        band = (advised_kmh - half_band_kmh, advised_kmh + half_band_kmh)
        cue = "accelerate" if speed_kmh < band[0] else "ease off" if speed_kmh > band[1] else "hold"
    phase, countdown, distance = light if light is not None else ("none", None, None)
    return Display(speed_kmh, advised_kmh, band and band[0], band and band[1], 2.0 if advised_kmh else None, cue,
                   phase, None if countdown is None else round(countdown), None if distance is None else round(distance),
                   pedals.throttle if pedals else 0.0, pedals.brake if pedals else 0.0, False)


def drive(source, seconds, speed_mps=0.0, advised_kmh=None, red_until_s=None, stop_line_m=None):
    """Close the loop: the source reads the HUD drawn on the previous frame and drives Eq. 1.

    Returns arrays of time, position, speed (m/s), throttle and brake per frame.
    """
    s, v, display, rows = 0.0, speed_mps, None, []
    for k in range(int(round(seconds / FRAME_S))):
        t = k * FRAME_S
        pedals = source.read(FrameInput(k, t, FRAME_S, k // 30, k % 30 == 0, 0.0, v, display))
        s, v = vehicle_step(s, v, clip_control(applied_control(pedals, VEHICLE), VEHICLE), FRAME_S, VEHICLE)
        light = None
        if stop_line_m is not None and s < stop_line_m:
            t_next = t + FRAME_S
            light = ("red", red_until_s - t_next, stop_line_m - s) if t_next < red_until_s else \
                ("green", 30.0, stop_line_m - s)
        display = drawn(v, advised_kmh, light=light, pedals=pedals)
        rows.append((t, s, v, pedals.throttle, pedals.brake))
    return np.array(rows).T


def test_hud_participants_never_read_the_advised_acceleration_or_the_true_speed():
    t, _, v, _, _ = drive(make_participant("pedal", 1, "ramp", VEHICLE), 20, advised_kmh=45)
    displays = [None] + [drawn(speed, 45) for speed in v[:-1]]
    rng = np.random.default_rng(3)
    for kind, mode in HUD_DRIVERS:
        runs = []
        for advised in (rng.uniform(-50, 50, t.size), rng.uniform(-50, 50, t.size)):
            source = make_participant(kind, 7, mode, VEHICLE, seed=2)
            runs.append([source.read(FrameInput(k, tk, FRAME_S, k // 30, k % 30 == 0, float(advised[k]),
                                                float(rng.uniform(0, 30)), displays[k]))
                         for k, tk in enumerate(t)])
        assert runs[0] == runs[1], kind


@pytest.mark.parametrize("kind, mode", HUD_DRIVERS)
def test_a_step_on_the_display_reaches_the_pedals_only_after_the_perception_delay(kind, mode):
    step_s = 2.0
    first_change = []
    for slow in (False, True):
        source = make_participant(kind, 4, mode, VEHICLE, seed=1)
        pedals = []
        for k in range(int(5 / FRAME_S)):
            t = k * FRAME_S
            speed = 40 / 3.6 if slow and t >= step_s else 50 / 3.6  # the needle drops by 10 km/h at 2 s
            pedals.append(source.read(FrameInput(k, t, FRAME_S, 0, False, 0.0, 0.0, drawn(speed, 50))))
        first_change.append(pedals)
    times = np.arange(len(first_change[0])) * FRAME_S
    differs = [a != b for a, b in zip(*first_change)]
    delay = source.params.delay_s
    assert not any(d for d, t in zip(differs, times) if t < step_s + delay - 1e-9)
    assert any(d for d, t in zip(differs, times) if t < step_s + delay + 2 * FRAME_S)


@settings(max_examples=8, deadline=None)
@given(numbers)
def test_the_keyboard_participant_moves_the_pedals_only_as_fast_as_the_keyboards_ramps(number):
    source = make_participant("keyboard", number, "ramp", VEHICLE)
    assert isinstance(source.keyboard, KeyboardInput) and source.keyboard.mode == "ramp"
    _, _, _, throttle, brake = drive(source, 40, speed_mps=40 / 3.6, advised_kmh=50, red_until_s=25, stop_line_m=100)
    for pedal in (throttle, brake):
        change = np.diff(np.concatenate([[0.0], pedal]))
        assert change.max() <= 1.5 * FRAME_S + 1e-12 and change.min() >= -3.0 * FRAME_S - 1e-12
    assert throttle.max() > 0 and brake.max() > 0


@settings(max_examples=8, deadline=None)
@given(numbers)
def test_in_lever_mode_the_participant_taps_one_step_per_dwell_and_the_lever_holds_its_level(number):
    source = make_participant("keyboard", number, "lever", VEHICLE)
    t, _, v, throttle, brake = drive(source, 60, advised_kmh=50)
    level = throttle - brake
    moves = np.flatnonzero(np.abs(np.diff(level)) > 1e-9) + 1
    assert np.allclose(np.abs(np.diff(level)[moves - 1]), 0.1)
    assert np.all(np.diff(t[moves]) >= source.params.dwell_s - FRAME_S - 1e-9)
    held_s = np.diff(t[moves])[level[moves[:-1]] > 0]
    assert held_s.max() >= 2.0  # no key is held between taps, yet the throttle stays where it was put
    assert abs(np.mean(v[t > 30]) * 3.6 - 50) <= 3


@settings(max_examples=10, deadline=None)
@given(numbers, st.integers(min_value=0, max_value=100))
def test_the_pedal_participant_settles_within_the_band_around_a_constant_advised_speed(number, seed):
    t, _, v, _, _ = drive(make_participant("pedal", number, "ramp", VEHICLE, seed=seed), 60, advised_kmh=50)
    settled = v[t > 30] * 3.6
    assert np.all((settled >= 47 - 0.5) & (settled < 53 + 0.5))  # the needle stays inside the band drawn


@settings(max_examples=6, deadline=None)
@given(numbers)
def test_the_keyboard_relay_keeps_the_speed_about_the_marker(number):
    t, _, v, _, _ = drive(make_participant("keyboard", number, "ramp", VEHICLE), 60, advised_kmh=50)
    settled = v[t > 30] * 3.6
    assert abs(np.mean(settled) - 50) <= 3 and np.mean(np.abs(settled - 50) <= 3.5) >= 0.8


@pytest.mark.parametrize("advised_kmh", [50, None])
@pytest.mark.parametrize("kind, mode", HUD_DRIVERS)
@settings(max_examples=5, deadline=None)
@given(number=numbers)
def test_they_stop_before_a_red_light_drawn_close_ahead_and_go_on_green(kind, mode, advised_kmh, number):
    t, s, v, _, _ = drive(make_participant(kind, number, mode, VEHICLE, seed=number), 40, speed_mps=50 / 3.6,
                          advised_kmh=advised_kmh, red_until_s=25, stop_line_m=100)
    red = t < 25
    assert s[red].max() < 100  # never past the stop line on red
    assert v[red].min() == 0.0  # they stood
    assert s[-1] > 100  # and drove on after it turned green


@pytest.mark.parametrize("kind, mode", HUD_DRIVERS)
def test_without_advice_they_drive_at_a_comfortable_speed_of_their_own(kind, mode):
    source = make_participant(kind, 11, mode, VEHICLE, seed=0)
    t, _, v, _, _ = drive(source, 60)
    cruise_kmh = source.params.cruise_fraction * VEHICLE.v_max_mps * 3.6
    assert abs(np.mean(v[t > 30]) * 3.6 - cruise_kmh) <= 4


def test_the_keyboard_participant_never_presses_up_while_the_cue_says_ease_off():
    source = make_participant("keyboard", 2, "ramp", VEHICLE)
    too_slow = dataclasses.replace(drawn(30 / 3.6, 50), cue="ease off")
    for k in range(120):
        source.read(FrameInput(k, k * FRAME_S, FRAME_S, 0, False, 0.0, 0.0, too_slow))
        assert not source.keys[0]
    source.read(FrameInput(120, 2.0, FRAME_S, 0, False, 0.0, 0.0, drawn(30 / 3.6, 50)))
    assert any(source.read(FrameInput(k, k * FRAME_S, FRAME_S, 0, False, 0.0, 0.0, drawn(30 / 3.6, 50))).throttle
               for k in range(121, 200))


@pytest.mark.parametrize("number", [1, 7, 13])
def test_the_keyboard_relay_takes_accelerate_inside_the_band_but_not_towards_a_light_it_stops_for(number):
    # 32 km/h inside the band about 34 km/h, the cue saying accelerate; ahead, a green with 5 s
    # left 300 m away (34 s at that speed): a green they will not make, so they stop for it.
    urged = dataclasses.replace(drawn(32 / 3.6, 34, light=("green", 5.0, 300.0)), cue="accelerate")
    free = dataclasses.replace(urged, light_phase="none", light_countdown_s=None, light_distance_m=None)
    pressed = {}
    for name, shown in (("stopping", urged), ("free", free)):
        source, ups = make_participant("keyboard", number, "ramp", VEHICLE), []
        for k in range(120):
            source.read(FrameInput(k, k * FRAME_S, FRAME_S, 0, False, 0.0, 0.0, shown))
            ups.append(source.keys[0])  # Up held after this read
        pressed[name] = ups
    assert any(pressed["free"]) and not any(pressed["stopping"])


def test_without_a_drawn_band_the_keyboard_relay_leaves_errors_within_its_own_threshold_alone():
    source = make_participant("keyboard", 5, "ramp", VEHICLE)
    marker_kmh, threshold = 50, source.params.threshold_kmh
    for k, below_kmh in enumerate([threshold - 0.5] * 60 + [threshold + 1.5] * 60):
        shown = dataclasses.replace(drawn(0.0, marker_kmh), speed_kmh=round(marker_kmh - below_kmh),
                                    band_low_kmh=None, band_high_kmh=None, cue="hold")
        source.read(FrameInput(k, k * FRAME_S, FRAME_S, 0, False, 0.0, 0.0, shown))
        if k < 60:
            assert source.keys == (False, False)
    assert source.keys == (True, False)


@settings(max_examples=50, deadline=None)
@given(numbers)
def test_parameters_are_reproducible_from_the_participant_number_and_within_the_documented_ranges(number):
    for params_of, ranges in ((KeyboardParticipantParams, KEYBOARD_RANGES), (PedalParticipantParams, PEDAL_RANGES)):
        params = params_of.draw(number)
        assert params == params_of.draw(number)
        assert [f.name for f in dataclasses.fields(params)] == list(ranges)
        for name, (low, high) in ranges.items():
            assert low <= getattr(params, name) <= high
        assert params != params_of.draw(number + 1)
    assert make_participant("keyboard", number, "lever", VEHICLE).describe()["params"] == \
        dataclasses.asdict(KeyboardParticipantParams.draw(number))


def test_each_kind_is_an_input_source_describing_itself():
    keyboard = make_participant("keyboard", 3, "lever", VEHICLE)
    pedal = make_participant("pedal", 3, "ramp", VEHICLE)
    perfect = make_participant("perfect", 3, "ramp", VEHICLE)
    assert isinstance(keyboard, KeyboardParticipant) and isinstance(pedal, PedalParticipant)
    assert isinstance(perfect, SyntheticInput) and not perfect.per_frame
    assert set(PARTICIPANT_KINDS) == {"keyboard", "pedal", "perfect"}
    assert keyboard.describe()["keyboard_mode"] == "lever" and keyboard.describe()["driver"] == "keyboard"
    assert pedal.describe()["params"] == dataclasses.asdict(PedalParticipantParams.draw(3))
    for source in (keyboard, pedal, perfect):
        assert source.name == "synthetic" and source.describe()["device"] == "synthetic"
        assert source.handle_event(object()) is None


def test_the_perfect_reference_applies_the_advice_exactly_per_control_step():
    perfect = make_participant("perfect", 0, "ramp", VEHICLE)
    first = perfect.read(FrameInput(0, 0.0, FRAME_S, 0, True, 1.2, 10.0))
    held = perfect.read(FrameInput(1, FRAME_S, FRAME_S, 0, False, -2.0, 10.0))
    assert first == held == pedals_for(1.2, VEHICLE)
    assert perfect.read(FrameInput(30, 0.5, FRAME_S, 1, True, -2.0, 10.0)) == pedals_for(-2.0, VEHICLE)


@pytest.mark.parametrize("args, field", [(("walker", 1, "ramp"), "kind"), (("keyboard", 1, "toggle"), "keyboard_mode"),
                                         (("pedal", -1, "ramp"), "number")])
def test_a_bad_kind_mode_or_number_is_refused_naming_it(args, field):
    with pytest.raises(ValueError, match=field):
        make_participant(*args, VEHICLE)


def open_loop_controls(source, displays) -> np.ndarray:
    """The control a source applies per frame on a fixed sequence of displays (no loop closed)."""
    return np.array([applied_control(source.read(FrameInput(k, k * FRAME_S, FRAME_S, k // 30, k % 30 == 0, 0.0, 0.0,
                                                             d)), VEHICLE) for k, d in enumerate(displays)])


def wandering_displays(seconds: float = 30.0) -> list[Display]:
    """A needle wandering 8 km/h about a marker at 50 km/h, drawn as the HUD draws it."""
    t = np.arange(int(round(seconds / FRAME_S))) * FRAME_S
    return [drawn((50 + 8 * np.sin(tk / 3)) / 3.6, 50) for tk in t]


@pytest.mark.parametrize("kind, mode", HUD_DRIVERS)
def test_an_error_scale_of_one_is_the_participant_as_drawn_bit_for_bit(kind, mode):
    scaled, plain = (make_participant(kind, 6, mode, VEHICLE, seed=4, **extra) for extra in ({"error_scale": 1}, {}))
    assert np.array_equal(drive(scaled, 30, 40 / 3.6, 50, 20, 120), drive(plain, 30, 40 / 3.6, 50, 20, 120))
    assert scaled.describe() == plain.describe() and "error_scale" not in plain.describe()  # sidecars as before


@settings(max_examples=10, deadline=None)
@given(numbers, st.floats(min_value=1.5, max_value=10.0))
def test_on_the_same_displays_a_pedal_participants_noise_is_error_scale_times_larger(number, factor):
    displays = wandering_displays()
    noiseless = dataclasses.replace(PedalParticipantParams.draw(number), noise_mps2=0.0)
    stream = lambda: np.random.default_rng([number, 23, 1])
    quiet = open_loop_controls(PedalParticipant(noiseless, VEHICLE, stream()), displays)
    drawn_noise = open_loop_controls(make_participant("pedal", number, "ramp", VEHICLE, seed=1), displays) - quiet
    scaled = make_participant("pedal", number, "ramp", VEHICLE, seed=1, error_scale=factor)
    assert scaled.describe()["error_scale"] == factor and scaled.params == PedalParticipantParams.draw(number)
    within = np.abs(quiet + factor * drawn_noise) < VEHICLE.u_max_mps2 - 0.01  # not clipped at the car's bounds
    within &= quiet + factor * drawn_noise > VEHICLE.u_min_mps2 + 0.01
    noise = open_loop_controls(scaled, displays) - quiet
    np.testing.assert_allclose(noise[within], factor * drawn_noise[within], rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("kind, mode", HUD_DRIVERS)
def test_a_larger_error_scale_gives_a_larger_tracking_error(kind, mode):
    def rms_kmh(number: int, factor: float) -> float:
        t, _, v, _, _ = drive(make_participant(kind, number, mode, VEHICLE, seed=2, error_scale=factor), 60,
                              speed_mps=40 / 3.6, advised_kmh=50)
        return float(np.sqrt(np.mean((v[t > 20] * 3.6 - 50) ** 2)))
    for number in (1, 5, 9):
        assert rms_kmh(number, 3.0) > rms_kmh(number, 1.0)


def test_a_keyboard_participant_with_a_scaled_error_brakes_only_beyond_a_band_that_many_times_wider():
    first_down = {}
    for factor in (1.0, 3.0):
        source = make_participant("keyboard", 5, "ramp", VEHICLE, error_scale=factor)
        for k in range(40 * 60):  # the needle creeps up 1 km/h a second above a 47-53 band about 50 km/h
            shown = dataclasses.replace(drawn(0.0, 50), speed_kmh=50 + k // 60, cue="hold")
            source.read(FrameInput(k, k * FRAME_S, FRAME_S, 0, False, 0.0, 0.0, shown))
            if source.keys[1]:
                first_down[factor] = k * FRAME_S
                break
    p = source.params  # Down once above the band by the brake margin, seen delay_s late, switched within a dwell
    for factor, edge_kmh in ((1.0, 53 + p.brake_margin_kmh), (3.0, 50 + 3 * 3 + 3 * p.brake_margin_kmh)):
        seen_kmh = math.floor(edge_kmh) + 1  # the first whole km/h above the edge, shown from (seen - 50) s
        assert seen_kmh - 50 + p.delay_s - FRAME_S <= first_down[factor] <= seen_kmh - 50 + p.delay_s + p.dwell_s


@pytest.mark.parametrize("kind, factor", [("pedal", 0.0), ("pedal", -1.0), ("keyboard", 10.5), ("pedal", math.nan),
                                          ("perfect", 2.0)])
def test_an_error_scale_out_of_range_or_for_the_perfect_follower_is_refused(kind, factor):
    with pytest.raises(ValueError, match="error_scale"):
        make_participant(kind, 1, "ramp", VEHICLE, error_scale=factor)


@pytest.mark.parametrize("flags, names", [
    (("--synthetic", "perfect", "--error-scale", "passive=2"), "--synthetic keyboard or pedal"),
    (("--synthetic", "markov:paper-scenario-1", "--error-scale", "passive=2"), "--synthetic keyboard or pedal"),
    (("--synthetic", "pedal", "--error-scale", "oracle=2"), "a condition of protocol default"),
    (("--synthetic", "pedal", "--error-scale", "passive"), "CONDITION=FACTOR"),
    (("--synthetic", "pedal", "--error-scale", "passive=0"), "(0, 10]"),
    (("--synthetic", "keyboard", "--error-scale", "passive=11"), "(0, 10]"),
    (("--synthetic", "pedal", "--error-scale", "passive=nan"), "(0, 10]"),
    (("--synthetic", "pedal", "--error-scale", "passive=x"), "(0, 10]"),
    (("--synthetic", "pedal", "--error-scale", "passive=2", "--error-scale", "passive=3"), "passive given twice"),
])
def test_a_bad_planted_error_scale_is_refused_in_one_line_before_anything_is_written(flags, names, tmp_path, capsys):
    argv = ["session", "--participant", "P01", "--headless", *flags, "--duration", "1", "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--error-scale" in err and names in err
    assert not (tmp_path / "o").exists()
