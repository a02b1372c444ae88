"""A keyboard participant who reads the cue literally: they do what it says, whatever
they judge of the band (docs/design.md §11.1)."""

import dataclasses
import json

import numpy as np
import pytest

from sim.vehicle import clip_control, speed_after_holding_mps, step as vehicle_step
from study.cli import main
from study.lab.cohort import CohortPlan
from study.lab.cue import Cue, ease_off_or_brake
from study.lab.inputs import FrameInput, Pedals, applied_control
from study.lab.participants import KEYBOARD_READINGS, make_participant
from study.lab.preview import Preview
from study.lab.protocol import load_protocol
from tests.test_hud_participants import FRAME_S, VEHICLE, drawn

READERS = [("lever", "band"), ("lever", "literal"), ("ramp", "band"), ("ramp", "literal")]


def keys_held(source, shown, seconds=2.0):
    """The (up, down) keys after each read of the same display for ``seconds``."""
    held = []
    for k in range(int(round(seconds / FRAME_S))):
        source.read(FrameInput(k, k * FRAME_S, FRAME_S, k // 30, k % 30 == 0, 0.0, 0.0, shown))
        held.append(source.keys)
    return np.array(held)


@pytest.mark.parametrize("number", [2, 9, 17])
def test_a_literal_lever_reader_eases_off_inside_the_band_and_a_band_reader_does_not(number):
    # 50 km/h in the middle of the band about 50 km/h, on 40% throttle, the cue saying ease off
    # (the car heads above the band by the marker's time)
    shown = dataclasses.replace(drawn(50 / 3.6, 50, pedals=Pedals(0.4, 0.0)), cue="ease off")
    literal = keys_held(make_participant("keyboard", number, "lever", VEHICLE, reading="literal"), shown)
    band = keys_held(make_participant("keyboard", number, "lever", VEHICLE), shown)
    assert literal[:, 1].any() and not literal[:, 0].any()
    assert not band.any()


@pytest.mark.parametrize("mode", ["lever", "ramp"])
def test_a_literal_reader_told_to_ease_off_off_the_throttle_never_brakes(mode):
    shown = dataclasses.replace(drawn(52 / 3.6, 50), cue="ease off")  # coasting, inside the band
    assert not keys_held(make_participant("keyboard", 4, mode, VEHICLE, reading="literal"), shown).any()


@pytest.mark.parametrize("mode", ["lever", "ramp"])
def test_a_literal_reader_brakes_on_the_brake_cue_where_a_band_reader_waits_for_their_margin(mode):
    # 54 km/h, 1 km/h above the band's top: inside every band reader's brake margin (1 to 4 km/h)
    number = next(n for n in range(50) if make_participant("keyboard", n, mode, VEHICLE).params.brake_margin_kmh > 1.5)
    shown = dataclasses.replace(drawn(54 / 3.6, 50), cue="brake")
    assert keys_held(make_participant("keyboard", number, mode, VEHICLE, reading="literal"), shown)[:, 1].any()
    assert not keys_held(make_participant("keyboard", number, mode, VEHICLE), shown)[:, 1].any()


@pytest.mark.parametrize("mode", ["lever", "ramp"])
def test_a_literal_reader_holds_still_on_hold_even_below_the_band(mode):
    shown = dataclasses.replace(drawn(40 / 3.6, 50), cue="hold")  # 7 km/h below the band
    assert not keys_held(make_participant("keyboard", 6, mode, VEHICLE, reading="literal"), shown).any()
    assert keys_held(make_participant("keyboard", 6, mode, VEHICLE), shown)[:, 0].any()


@pytest.mark.parametrize("mode", ["lever", "ramp"])
def test_a_literal_reader_does_not_take_accelerate_towards_a_light_they_stop_for(mode):
    # a green with 5 s left 300 m away at 32 km/h: one they will not make, so they stop for it
    urged = dataclasses.replace(drawn(32 / 3.6, 34, light=("green", 5.0, 300.0)), cue="accelerate")
    free = dataclasses.replace(urged, light_phase="none", light_countdown_s=None, light_distance_m=None)
    ups = {name: keys_held(make_participant("keyboard", 7, mode, VEHICLE, reading="literal"), shown)[:, 0]
           for name, shown in (("stopping", urged), ("free", free))}
    assert ups["free"].any() and not ups["stopping"].any()


def drive_with_the_cue(source, seconds, speed_mps, marker_kmh, half_band_kmh=3.0, preview_s=2.0):
    """Close the loop on a steady marker with the HUD's own cue: it judges the speed the car
    heads for by the marker's time (:meth:`study.lab.advice_shown.AdviceShown.cue_at`).

    Returns arrays of time and speed (m/s) per frame.
    """
    preview = Preview(marker_kmh / 3.6, (marker_kmh - half_band_kmh) / 3.6, (marker_kmh + half_band_kmh) / 3.6,
                      preview_s)
    cue, s, v, display, rows = Cue(), 0.0, speed_mps, None, []
    for k in range(int(round(seconds / FRAME_S))):
        t = k * FRAME_S
        pedals = source.read(FrameInput(k, t, FRAME_S, k // 30, k % 30 == 0, 0.0, v, display))
        applied = clip_control(applied_control(pedals, VEHICLE), VEHICLE)
        s, v = vehicle_step(s, v, applied, FRAME_S, VEHICLE)
        told = cue.update(speed_after_holding_mps(v, applied, preview_s, VEHICLE), preview, t + FRAME_S)
        told = ease_off_or_brake(told, speed_after_holding_mps(v, 0.0, preview_s, VEHICLE), preview)
        display = dataclasses.replace(drawn(v, marker_kmh, half_band_kmh, pedals=pedals), cue=told)
        rows.append((t, v))
    return np.array(rows).T


@pytest.mark.parametrize("mode", ["lever", "ramp"])
def test_a_literal_reader_stopping_for_a_light_still_brakes_on_the_brake_cue(mode):
    # 38 km/h, a red 80 m ahead with 20 s left: they stop for it and, slower than the speed
    # their stop needs braking at, hold their approach speed; "brake" (for a car stopped at the
    # light ahead, which they are not shown) must still brake them
    shown = dataclasses.replace(drawn(38 / 3.6, 38, light=("red", 20.0, 80.0)), cue="brake")
    held = {reading: keys_held(make_participant("keyboard", 13, mode, VEHICLE, reading=reading), shown)
            for reading in KEYBOARD_READINGS}
    assert held["literal"][:, 1].any() and not held["literal"][:, 0].any()
    assert not held["band"][:, 1].any()  # as before there was a literal reader


@pytest.mark.parametrize("mode, reading", READERS)
def test_every_reader_settles_near_a_steady_marker_under_the_huds_cue(mode, reading):
    for number in (1, 8, 15):
        t, v = drive_with_the_cue(make_participant("keyboard", number, mode, VEHICLE, reading=reading), 60,
                                  30 / 3.6, 50)
        late = v[t > 40] * 3.6
        assert abs(np.mean(late) - 50) <= 3 and np.max(np.abs(late - 50)) <= 6, (number, late.min(), late.max())


def test_a_literal_reader_is_described_as_one_and_a_band_reader_as_before():
    literal = make_participant("keyboard", 3, "lever", VEHICLE, reading="literal").describe()
    assert literal["reading"] == "literal"
    assert "reading" not in make_participant("keyboard", 3, "lever", VEHICLE).describe()
    assert set(KEYBOARD_READINGS) == {"band", "literal"}


@pytest.mark.parametrize("kwargs, field", [({"reading": "skim"}, "reading"),
                                           ({"reading": "literal", "error_scale": 2.0}, "error_scale")])
def test_an_unknown_reading_or_a_scaled_literal_reader_is_refused_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        make_participant("keyboard", 1, "ramp", VEHICLE, **kwargs)


def test_a_cohort_of_literal_readers_is_another_configuration_and_the_band_readers_keep_theirs():
    protocol = load_protocol(None)
    band = CohortPlan(protocol, "default", "keyboard").configuration()
    literal = CohortPlan(protocol, "default", "keyboard", keyboard_reading="literal").configuration()
    assert "keyboard_reading" not in band  # roots recorded before there was a choice resume
    assert literal == {**band, "keyboard_reading": "literal"}


def test_a_session_with_a_literal_reader_records_the_reading_in_every_run(tmp_path):
    out = tmp_path / "o"
    assert main(["session", "--participant", "P02", "--headless", "--synthetic", "keyboard", "--keyboard-reading",
                 "literal", "--duration", "4", "--out", str(out)]) == 0
    sidecars = [json.loads(p.read_text()) for p in sorted(out.glob("sub-P02/ses-1/beh/*_beh.json"))]
    assert sidecars and all(s["input"]["reading"] == "literal" for s in sidecars)
