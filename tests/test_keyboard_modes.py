"""The keyboard as pedals: ramp mode (held keys ramp, released pedals spring back) and lever mode
(each press steps one held level in [-1, 1]), read from key events so that no press is lost."""

import os

import pygame
import pytest
from hypothesis import given, settings, strategies as st

from study.lab.inputs import FrameInput, KeyboardInput

FRAME_S = 1 / 60


def frame(k: int) -> FrameInput:
    return FrameInput(k, k * FRAME_S, FRAME_S, k // 30, k % 30 == 0, 0.0, 10.0)


def key(kind: int, code: int) -> pygame.event.Event:
    return pygame.event.Event(kind, key=code)


def tap(code: int) -> list[pygame.event.Event]:
    """A key pressed and released."""
    return [key(pygame.KEYDOWN, code), key(pygame.KEYUP, code)]


def pedals_over(states, **kwargs):
    """A keyboard whose keys go through ``states`` ((up, down) held at each read), pressed and
    released by key events before each read, and its pedals."""
    keyboard, pedals, before = KeyboardInput(**kwargs), [], (False, False)
    for k, state in enumerate(states):
        for code, now, was in zip((pygame.K_UP, pygame.K_DOWN), state, before):
            if now != was:
                keyboard.handle_event(key(pygame.KEYDOWN if now else pygame.KEYUP, code))
        before = state
        pedals.append(keyboard.read(frame(k)))
    return keyboard, pedals


def pedals_after(events_per_frame, **kwargs):
    """A keyboard handed each frame's key events before that frame's read, and its pedals."""
    keyboard = KeyboardInput(**kwargs)
    pedals = []
    for k, events in enumerate(events_per_frame):
        for event in events:
            keyboard.handle_event(event)
        pedals.append(keyboard.read(frame(k)))
    return keyboard, pedals


def test_ramp_mode_ramps_a_held_key_and_springs_it_back_as_before():
    _, pedals = pedals_over([(True, False)] * 30 + [(False, False)] * 10 + [(False, True)] * 12)
    assert pedals[29].throttle == pytest.approx(30 * 1.5 / 60)  # 0.75
    assert pedals[39].throttle == pytest.approx(0.75 - 10 * 3.0 / 60)  # 0.25
    assert pedals[51].brake == pytest.approx(12 * 1.5 / 60) and pedals[51].throttle == 0.0


def test_lever_mode_steps_once_per_press_however_long_the_key_is_held():
    keyboard, pedals = pedals_over([(True, False)] * 40 + [(False, False)] * 5 + [(True, False)] * 3,
                                   mode="lever", lever_step=0.1)
    assert pedals[39].throttle == pytest.approx(0.1)
    assert pedals[44].throttle == pytest.approx(0.1)  # released: nothing springs back
    assert pedals[47].throttle == pytest.approx(0.2) and keyboard.level == pytest.approx(0.2)


def test_lever_presses_of_down_go_through_zero_into_the_brake_and_saturate_at_full_brake():
    taps = [(False, True), (False, False)] * 14
    _, pedals = pedals_over([(True, False), (False, False)] * 2 + taps, mode="lever", lever_step=0.1)
    assert pedals[3].throttle == pytest.approx(0.2)
    assert pedals[3 + 2 * 2].throttle == 0.0 and pedals[3 + 2 * 2].brake == 0.0
    assert pedals[3 + 2 * 5].brake == pytest.approx(0.3)
    assert pedals[-1].brake == 1.0 and pedals[-1].throttle == 0.0  # 12 presses down from 0.2: saturated


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.booleans(), st.booleans()), max_size=80), st.sampled_from([0.05, 0.1, 0.25, 0.3, 1.0]))
def test_the_lever_level_is_the_clipped_sum_of_presses_and_never_springs_back(states, step):
    keyboard, pedals = pedals_over(states, mode="lever", lever_step=step)
    level, before = 0.0, (False, False)
    for (up, down), p in zip(states, pedals):
        presses = int(up and not before[0]) - int(down and not before[1])
        level = min(max(level + presses * step, -1.0), 1.0)
        before = (up, down)
        assert p.throttle == pytest.approx(max(level, 0.0), abs=1e-9)
        assert p.brake == pytest.approx(max(-level, 0.0), abs=1e-9)
        assert p.throttle == 0.0 or p.brake == 0.0


def test_the_keys_are_the_arrows_or_w_and_s():
    _, pedals = pedals_after([[key(pygame.KEYDOWN, pygame.K_w)], [key(pygame.KEYDOWN, pygame.K_s)],
                              [key(pygame.KEYUP, pygame.K_w), key(pygame.KEYDOWN, pygame.K_a)]])
    assert pedals[0].throttle == pytest.approx(1.5 / 60) and pedals[0].brake == 0.0
    assert pedals[1].throttle == pytest.approx(2 * 1.5 / 60) and pedals[1].brake == pytest.approx(1.5 / 60)
    assert pedals[2].throttle == pytest.approx(2 * 1.5 / 60 - 3.0 / 60)  # A is no pedal key
    assert pedals[2].brake == pytest.approx(2 * 1.5 / 60)


def test_a_lever_tap_pressed_and_released_within_one_frame_moves_the_lever():
    keyboard, pedals = pedals_after([tap(pygame.K_UP), [], tap(pygame.K_DOWN) + tap(pygame.K_DOWN)], mode="lever")
    assert pedals[0].throttle == pytest.approx(0.1) and pedals[1].throttle == pytest.approx(0.1)
    assert pedals[2].brake == pytest.approx(0.1) and keyboard.level == pytest.approx(-0.1)


def test_taps_faster_than_the_frame_rate_each_move_the_lever_once():
    """Seven taps of Up over three frames, then seven of Down in one: +0.7, then back to 0."""
    ups = [tap(pygame.K_UP) * 3, tap(pygame.K_UP) * 2, tap(pygame.K_UP) * 2]
    keyboard, pedals = pedals_after([*ups, tap(pygame.K_DOWN) * 7], mode="lever")
    assert [p.throttle for p in pedals[:3]] == pytest.approx([0.3, 0.5, 0.7])
    assert keyboard.level == 0.0 and pedals[3] == pedals[3].__class__(0.0, 0.0)


def test_a_held_key_repeating_is_one_press_of_the_lever():
    repeats = [key(pygame.KEYDOWN, pygame.K_UP)] * 5
    keyboard, _ = pedals_after([repeats, repeats, [key(pygame.KEYUP, pygame.K_UP)]], mode="lever")
    assert keyboard.level == pytest.approx(0.1)


def test_a_ramp_tap_within_one_frame_ramps_that_frame_and_springs_back_after():
    _, pedals = pedals_after([tap(pygame.K_UP), [], tap(pygame.K_DOWN)])
    assert pedals[0].throttle == pytest.approx(1.5 / 60)
    assert pedals[1].throttle == pytest.approx(0.0)
    assert pedals[2].brake == pytest.approx(1.5 / 60)


def test_a_window_that_loses_focus_releases_the_held_keys():
    _, pedals = pedals_after([[key(pygame.KEYDOWN, pygame.K_UP)], [pygame.event.Event(pygame.WINDOWFOCUSLOST)]])
    assert pedals[0].throttle == pytest.approx(1.5 / 60) and pedals[1].throttle == 0.0


def test_key_events_posted_to_the_queue_within_one_frame_all_reach_the_lever(monkeypatch):
    """Through SDL's own event queue, as the HUD loop reads it: pairs of KEYDOWN and KEYUP
    posted between two frames, none lost, and key repeat off."""
    monkeypatch.setitem(os.environ, "SDL_VIDEODRIVER", "dummy")
    pygame.display.init()
    try:
        pygame.display.set_mode((64, 64))
        keyboard = KeyboardInput(mode="lever")
        pygame.key.set_repeat(100, 50)
        keyboard.start()
        assert pygame.key.get_repeat() == (0, 0)
        levels = []
        for taps in (3, 2, 2):
            pygame.event.clear()
            for event in tap(pygame.K_UP) * taps:
                pygame.event.post(event)
            for event in pygame.event.get():
                keyboard.handle_event(event)
            levels.append(keyboard.read(frame(len(levels))).throttle)
        assert levels == pytest.approx([0.3, 0.5, 0.7])
    finally:
        pygame.display.quit()


def test_the_keyboard_describes_its_mode_and_step():
    assert KeyboardInput(mode="lever", lever_step=0.2).describe() == {
        "device": "keyboard", "mode": "lever", "press_per_s": 1.5, "release_per_s": 3.0, "lever_step": 0.2}


@pytest.mark.parametrize("kwargs, field", [({"mode": "toggle"}, "mode"), ({"lever_step": 0.0}, "lever_step"),
                                           ({"lever_step": 1.5}, "lever_step"), ({"press_per_s": 0}, "press_per_s"),
                                           ({"release_per_s": -1}, "release_per_s")])
def test_a_bad_mode_or_rate_is_refused_naming_it(kwargs, field):
    with pytest.raises(ValueError, match=field):
        KeyboardInput(**kwargs)
