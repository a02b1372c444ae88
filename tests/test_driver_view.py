"""The road from the driver's seat: a pinhole projection, the HUD over it, the same Display as top-down."""

import dataclasses
import math

import numpy as np
import pygame
import pytest
from hypothesis import given, settings, strategies as st

from study.cli import main
from study.lab.driver_view import (CAR_HEIGHT_M, CAR_LENGTH_M, CAR_WIDTH_M, DASH_PERIOD_M, EYE_BEHIND_FRONT_M,
                                   EYE_HEIGHT_M, FIELD_OF_VIEW_DEG, LAMP_ON, DriverView)
from study.lab.hud import Hud, HudState
from tests.test_hud_drawing import BANDED, NO_LIGHT

SIZE = (1280, 720)
F_PX = (SIZE[0] / 2) / math.tan(math.radians(FIELD_OF_VIEW_DEG / 2))


@pytest.fixture(scope="module")
def hud():
    return Hud(SIZE, view="driver")


def pixels(hud, state) -> np.ndarray:
    hud.draw(state)
    return pygame.surfarray.array3d(hud.screen)


@settings(max_examples=50, deadline=None)
@given(st.floats(-10.0, 10.0), st.floats(0.0, 3.0), st.floats(1.0, 500.0))
def test_a_point_is_drawn_where_a_pinhole_at_the_drivers_eye_sees_it(x_m, y_m, z_m):
    u, v = DriverView(SIZE).project(x_m, y_m, z_m)
    horizon = SIZE[1] * 0.36
    assert u == pytest.approx(SIZE[0] / 2 + F_PX * x_m / z_m)
    assert v == pytest.approx(horizon + F_PX * (EYE_HEIGHT_M - y_m) / z_m)


@pytest.mark.parametrize("gap_m", [10.0, 30.0, 60.0])
def test_the_car_ahead_is_drawn_at_its_true_size_for_its_distance(hud, gap_m):
    """The anchors' figure: a 1.8 x 1.5 m car 30 m ahead is about 67 x 55 px at 1280 px and 60 deg."""
    ahead = dataclasses.replace(NO_LIGHT, lead_position_m=NO_LIGHT.position_m + gap_m + CAR_LENGTH_M)
    without = dataclasses.replace(NO_LIGHT, lead_position_m=None)
    changed = np.any(pixels(hud, ahead) != pixels(hud, without), axis=2)
    columns, rows = np.nonzero(changed.any(axis=1))[0], np.nonzero(changed.any(axis=0))[0]
    z = gap_m + EYE_BEHIND_FRONT_M
    assert columns.max() - columns.min() + 1 == pytest.approx(F_PX * CAR_WIDTH_M / z, abs=2)
    assert rows.max() - rows.min() + 1 == pytest.approx(F_PX * CAR_HEIGHT_M / z, abs=2)


def test_the_lane_dashes_are_fixed_to_the_road_so_they_move_with_the_car(hud):
    here = pixels(hud, NO_LIGHT)
    assert np.array_equal(here, pixels(hud, dataclasses.replace(NO_LIGHT, position_m=NO_LIGHT.position_m
                                                                + DASH_PERIOD_M)))
    assert not np.array_equal(here, pixels(hud, dataclasses.replace(NO_LIGHT, position_m=NO_LIGHT.position_m
                                                                    + DASH_PERIOD_M / 2)))


@pytest.mark.parametrize("phase", ["red", "green"])
def test_the_signal_head_lights_the_lamp_of_its_phase(hud, phase):
    near = dataclasses.replace(BANDED, light_position_m=BANDED.position_m + 60.0, light_phase=phase)
    lit = np.all(pixels(hud, near)[:, : int(SIZE[1] * 0.36)] == LAMP_ON[phase], axis=2)  # above the horizon
    other = "green" if phase == "red" else "red"
    assert lit.sum() > 20
    assert not np.all(pixels(hud, near)[:, : int(SIZE[1] * 0.36)] == LAMP_ON[other], axis=2).any()


@pytest.mark.parametrize("state", [BANDED, NO_LIGHT, dataclasses.replace(BANDED, cue=None, advised_speed_mps=None)])
def test_both_views_draw_the_same_display_so_synthetic_participants_see_the_same(state):
    top, driver = Hud(SIZE, view="top"), Hud(SIZE, view="driver")
    assert driver.draw(state) == top.draw(state)


def test_a_protocol_with_an_unknown_view_exits_2_naming_the_key(tmp_path, capsys):
    protocol = tmp_path / "p.toml"
    protocol.write_text('view = "cockpit"\n[practice]\nname = "practice"\nduration_s = 2.0\n'
                        '[[blocks]]\nname = "b"\nduration_s = 2.0\n')
    assert main(["session", "--participant", "P01", "--headless", "--synthetic", "pedal", "--protocol",
                 str(protocol), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "view" in err and "driver or top" in err
    assert not (tmp_path / "out").exists()
