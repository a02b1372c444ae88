"""Eq. 1 and Eq. 2 against hand calculations with the paper's parameters.

The expected numbers are worked out here from the paper's constants, not from the
project's functions: k_d = 0.32 * 1.184 * 2.5 / (2 * 1200) = 3.946667e-4 1/m and
mu g = 0.015 * 9.81 = 0.14715 m/s^2.
"""

import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from sim.backend import EXACT, SCALAR
from sim.fuel import fuel_rate_mlps, miles_per_gallon
from sim.params import FuelParams, VehicleParams
from sim.vehicle import clip_control, step

VEHICLE, FUEL = VehicleParams(), FuelParams()
KD, MUG = 0.32 * 1.184 * 2.5 / (2 * 1200), 0.015 * 9.81


def test_drag_and_rolling_constants_match_the_paper():
    assert VEHICLE.drag_per_mass == pytest.approx(3.946667e-4, rel=1e-6)
    assert VEHICLE.rolling_mps2 == pytest.approx(MUG)


def test_cruise_at_20_mps_holds_speed_and_burns_the_cruise_rate():
    u = KD * 400 + MUG  # exactly balances drag and rolling resistance: a_hat = 0
    s, v = step(100.0, 20.0, u, 0.5, VEHICLE)
    assert (s, v) == pytest.approx((110.0, 20.0))
    # f_cruise(20) = 0.1569 + 0.49 - 0.2966 + 0.478 = 0.8283; f_accel = 0
    assert fuel_rate_mlps(20.0, u, VEHICLE, FUEL) == pytest.approx(0.8283, abs=1e-9)


def test_idling_burns_the_idle_rate_and_does_not_roll_back():
    s, v = step(50.0, 0.0, 0.0, 0.5, VEHICLE)
    assert (s, v) == (50.0, 0.0)
    assert fuel_rate_mlps(0.0, 0.0, VEHICLE, FUEL) == pytest.approx(0.1)


def test_braking_burns_the_idle_rate_and_decelerates_with_drag_and_rolling():
    s, v = step(0.0, 15.0, -2.0, 0.5, VEHICLE)
    # v' = 15 + 0.5 (-2 - 3.946667e-4 * 225 - 0.14715) = 13.88202
    assert v == pytest.approx(15.0 + 0.5 * (-2.0 - 0.0888 - 0.14715), abs=1e-6)
    assert s == pytest.approx(7.5)
    assert fuel_rate_mlps(15.0, -2.0, VEHICLE, FUEL) == pytest.approx(0.1)


def test_standing_with_throttle_counts_as_idle_fuel_but_starts_moving():
    # zeta = 1 at v = 0 whatever the pedal (Eq. 2)
    assert fuel_rate_mlps(0.0, 1.0, VEHICLE, FUEL) == pytest.approx(0.1)
    s, v = step(0.0, 0.0, 1.0, 0.5, VEHICLE)
    assert (s, v) == pytest.approx((0.0, 0.5 * (1.0 - MUG)))


def test_starting_from_rest_second_step_burns_cruise_plus_acceleration_fuel():
    v = 0.5 * (1.0 - MUG)  # 0.426425 m/s after one step at u = 1
    a_hat = 1.0 - KD * v * v - MUG
    cruise = 0.1569 + 2.450e-2 * v - 7.415e-4 * v ** 2 + 5.975e-5 * v ** 3
    accel = a_hat * (0.07224 + 9.681e-2 * v + 1.075e-3 * v ** 2)
    assert fuel_rate_mlps(v, 1.0, VEHICLE, FUEL) == pytest.approx(cruise + accel, rel=1e-9)
    # 0.167217 + 0.852778 * 0.113717 = 0.26419
    assert cruise + accel == pytest.approx(0.26419, abs=1e-5)


def test_speed_below_zero_is_floored_when_braking_to_a_stop():
    s, v = step(0.0, 0.5, -3.0, 0.5, VEHICLE)
    assert v == 0.0 and s == pytest.approx(0.25)


def test_applied_control_is_clipped_to_the_vehicle_bounds():
    assert clip_control(5.0, VEHICLE) == 2.0
    assert clip_control(-9.0, VEHICLE) == -3.0
    assert clip_control(0.3, VEHICLE) == 0.3


def test_miles_per_gallon_uses_us_units():
    # 1609.344 m on 3785.41 ml is one mile per gallon
    assert miles_per_gallon(1609.344 * 40, 3785.41) == pytest.approx(40.0)
    assert math.isnan(miles_per_gallon(100.0, 0.0))


@given(st.floats(0.0, 25.0), st.floats(-3.0, 2.0))
def test_fuel_rate_is_never_negative_and_backends_agree(speed, control):
    rate = fuel_rate_mlps(speed, control, VEHICLE, FUEL, SCALAR)
    assert rate >= 0.0
    assert float(fuel_rate_mlps(speed, control, VEHICLE, FUEL, EXACT)) == pytest.approx(rate, rel=1e-12)


@given(st.floats(0.0, 25.0), st.floats(-3.0, 2.0))
def test_speed_never_goes_negative(speed, control):
    assert step(0.0, speed, control, 0.5, VEHICLE, SCALAR)[1] >= 0.0


def test_numpy_backend_evaluates_whole_arrays():
    v = np.array([0.0, 10.0, 20.0])
    u = np.array([1.0, -1.0, KD * 400 + MUG])
    np.testing.assert_allclose(fuel_rate_mlps(v, u, VEHICLE, FUEL), [0.1, 0.1, 0.8283], atol=1e-9)
