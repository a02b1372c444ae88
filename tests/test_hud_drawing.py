"""The HUD draws exactly the Display a participant perceives: rounding, the band, the labels, the countdown."""

import dataclasses

import pygame
import pytest

from study.lab.cue import CUES
from study.lab.display import Display
from study.lab.hud import (ADVICE, BACKGROUND, BAND_ALPHA, BAND_INNER_PX, BAND_OUTER_PX, LIGHT_COLOURS, Hud,
                           HudState)

KMH = 1 / 3.6
BANDED = HudState(block="b", speed_mps=30 * KMH, advised_speed_mps=45 * KMH, advised_band_low_mps=38 * KMH,
                  advised_band_high_mps=54 * KMH, preview_s=2.0, cue="accelerate", position_m=100.0,
                  light_position_m=250.4, light_phase="red", light_countdown_s=11.2, throttle=0.4)
LEGACY = dataclasses.replace(BANDED, advised_band_low_mps=None, advised_band_high_mps=None, preview_s=None,
                             cue="hold")
NO_LIGHT = dataclasses.replace(BANDED, light_position_m=None, light_phase="none", light_countdown_s=None)
NO_ADVICE = dataclasses.replace(LEGACY, advised_speed_mps=None, cue=None)
PAUSED = dataclasses.replace(BANDED, paused="Press P to continue.", show_help=True)
FAR_LIGHT = dataclasses.replace(BANDED, light_position_m=100.0 + 400.0)


@pytest.fixture(scope="module")
def hud():
    return Hud((1280, 720))


@pytest.fixture
def drawn_words(hud, monkeypatch):
    words, text = [], hud.text
    monkeypatch.setattr(hud, "text", lambda w, *a, **k: (words.append(w), text(w, *a, **k))[1])
    return words


def test_the_display_rounds_as_the_hud_renders():
    shown = dataclasses.replace(BANDED, speed_mps=12.49, light_countdown_s=11.2, light_position_m=100.0 + 153.5,
                                throttle=1.2, brake=-0.1).display()
    assert shown == Display(speed_kmh=45, advised_kmh=45, band_low_kmh=38, band_high_kmh=54, preview_s=2.0,
                            cue="accelerate", light_phase="red", light_countdown_s=12, light_distance_m=154,
                            throttle=1.0, brake=0.0, paused=False)
    assert dataclasses.replace(BANDED, speed_mps=12.63).display().speed_kmh == 45  # 45.47 km/h


@pytest.mark.parametrize("countdown_s, shown_s", [(11.2, 12), (3.0, 3), (3.0 + 1e-12, 3), (0.01, 1), (0.0, 0)])
def test_the_countdown_shows_whole_seconds_rounded_up_as_traffic_countdowns_do(countdown_s, shown_s):
    assert dataclasses.replace(BANDED, light_countdown_s=countdown_s).display().light_countdown_s == shown_s


def test_the_legacy_marker_has_no_band_and_no_preview_and_a_block_without_advice_no_marker():
    legacy = LEGACY.display()
    assert (legacy.advised_kmh, legacy.band_low_kmh, legacy.band_high_kmh, legacy.preview_s) == (45, None, None, None)
    assert NO_ADVICE.display().advised_kmh is None and NO_ADVICE.display().cue is None
    assert NO_LIGHT.display().light_distance_m is None and PAUSED.display().paused


@pytest.mark.parametrize("state", [BANDED, LEGACY, NO_LIGHT, NO_ADVICE, PAUSED, FAR_LIGHT],
                         ids=["band", "legacy", "no light", "no advice", "paused", "far light"])
def test_every_number_drawn_comes_from_the_display(hud, drawn_words, state):
    shown = hud.draw(state)
    assert shown == state.display()
    assert f"{shown.speed_kmh} km/h" in drawn_words
    if shown.advised_kmh is not None:
        ahead = "" if shown.preview_s is None else " in 2 s"
        assert f"advised {shown.advised_kmh} km/h{ahead}" in drawn_words
    if shown.light_countdown_s is not None:
        assert f"{shown.light_phase.upper()}  {shown.light_countdown_s} s" in drawn_words
        assert f"{shown.light_distance_m} m to the stop line" in drawn_words


def test_a_light_beyond_the_road_strip_stays_visible_as_an_arrow_with_its_distance_and_countdown(hud, drawn_words):
    hud.draw(FAR_LIGHT)
    assert "400 m  12 s" in drawn_words
    edge = [hud.screen.get_at((x, y))[:3] for x in range(hud.width - 24, hud.width)
            for y in range(hud.road_top - 40, hud.road_top)]
    assert LIGHT_COLOURS["red"] in edge
    hud.draw(BANDED)  # in view: the stop line's own countdown above the road
    assert "12 s" in drawn_words


@pytest.mark.parametrize("ahead_m", [150.0, 255.0], ids=["mid-strip", "at the strip's right edge"])
def test_a_lights_countdown_is_drawn_beside_its_circle_not_over_it(hud, monkeypatch, ahead_m):
    rects, text = {}, hud.text
    monkeypatch.setattr(hud, "text", lambda w, *a, **k: rects.setdefault(w, text(w, *a, **k)))
    hud.draw(dataclasses.replace(BANDED, light_position_m=BANDED.position_m + ahead_m))
    metres = hud.width / 300.0  # the strip shows 40 m behind the car and 260 m ahead
    x = int((ahead_m + 40.0) * metres)
    circle = pygame.Rect(x - 16, hud.road_top - 38, 32, 32)
    label = rects["12 s"]
    assert not label.colliderect(circle) and label.right <= hud.width


def pixel(hud, kmh: float):
    g = hud.gauge
    x, y = g.point(g.angle(kmh), g.r + (BAND_INNER_PX + BAND_OUTER_PX) / 2)
    return tuple(hud.screen.get_at((round(x), round(y)))[:3])


def blend(colour, alpha):
    return tuple(b + (c - b) * alpha / 255 for c, b in zip(colour, BACKGROUND))


def test_the_band_is_a_translucent_advice_coloured_arc_around_the_marker(hud):
    hud.draw(BANDED)  # marker 45 km/h, band 38-54 km/h
    assert pixel(hud, 45) == ADVICE
    for inside in (40, 42, 49, 52):
        assert pixel(hud, inside) == pytest.approx(blend(ADVICE, BAND_ALPHA), abs=3)
    for outside in (34, 58):
        assert pixel(hud, outside) == BACKGROUND
    hud.draw(LEGACY)
    assert pixel(hud, 45) == ADVICE and pixel(hud, 42) == BACKGROUND


def test_the_marker_is_drawn_where_the_display_says_not_from_the_unrounded_state(hud, monkeypatch):
    shown = dataclasses.replace(LEGACY.display(), advised_kmh=70)
    monkeypatch.setattr(HudState, "display", lambda self: shown)
    assert hud.draw(LEGACY) is shown
    assert pixel(hud, 70) == ADVICE and pixel(hud, 45) == BACKGROUND


@pytest.mark.parametrize("cue", CUES)
def test_every_cue_is_drawn_and_only_brake_with_the_brake_keys_down_arrow(hud, drawn_words, cue):
    hud.draw(dataclasses.replace(BANDED, cue=cue))
    assert cue.upper() in drawn_words
    assert ("v" in drawn_words) == (cue == "brake")  # "ease off" is lift off and coast, not the Down key
