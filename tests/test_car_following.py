"""GLOSA's car following, which is also the MPC's safety layer: it leaves room for late reactions."""

import math

from hypothesis import assume, given, settings
from hypothesis import strategies as st

from assist.glosa import GlosaConfig, GlosaController
from sim.messages import Observation, V2VMessage
from sim.params import VehicleParams
from sim.vehicle import resistance_mps2

VEHICLE = VehicleParams()
STEP_S = 0.5


def following(position_m, speed_mps, lead_position_m, lead_speed_mps):
    lead = V2VMessage(sender=1, time_s=0.0, position_m=lead_position_m, speed_mps=lead_speed_mps)
    return Observation(vehicle=2, step=0, time_s=0.0, step_s=STEP_S, position_m=position_m, speed_mps=speed_mps,
                       spat=None, predecessor=lead, last_error_mps2=None)


def euler_braking_distance_m(speed_mps, decel_mps2):
    """Distance covered under s' = s + dt v, v' = max(0, v - dt b), stepped until standstill."""
    distance = 0.0
    while speed_mps > 0.0:
        distance += STEP_S * speed_mps
        speed_mps = max(0.0, speed_mps - STEP_S * decel_mps2)
    return distance


@settings(max_examples=200, deadline=None)
@given(gap_m=st.floats(5.0, 80.0), speed_mps=st.floats(1.0, 25.0), lead_speed_mps=st.floats(0.0, 25.0),
       reaction_s=st.sampled_from([0.0, 0.5, 1.0, 1.75, 2.5]))
def test_after_the_capped_step_a_driver_who_reacts_late_still_stops_behind_a_braking_car_ahead(
        gap_m, speed_mps, lead_speed_mps, reaction_s):
    config = GlosaConfig(reaction_s=reaction_s)
    controller = GlosaController(VEHICLE, config)
    obs = following(0.0, speed_mps, gap_m + VEHICLE.length_m, lead_speed_mps)
    accel = controller.following_cap_mps2(obs) - resistance_mps2(speed_mps, VEHICLE)
    assume(controller.following_cap_mps2(obs) > VEHICLE.u_min_mps2)  # the cap is reachable from this state
    speed_after = max(0.0, speed_mps + STEP_S * accel)
    # the follower holds that speed for its reaction time, then brakes at the planned deceleration
    stop_m = STEP_S * speed_mps + speed_after * reaction_s + euler_braking_distance_m(speed_after, config.decel_mps2)
    # the car ahead brakes as hard as assumed from now on (continuous braking stops it soonest)
    lead_stop_m = gap_m + STEP_S * lead_speed_mps + lead_speed_mps ** 2 / (2.0 * config.lead_decel_mps2)
    euler_slack_m = config.decel_mps2 * STEP_S ** 2 / 8.0  # the closed form's bound on stepped braking
    assert stop_m <= lead_stop_m - config.standstill_gap_m + euler_slack_m + 1e-9


def test_a_longer_reaction_time_lowers_the_cap_behind_a_slower_car():
    obs = following(0.0, 15.0, 40.0, 15.0)
    caps = [GlosaController(VEHICLE, GlosaConfig(reaction_s=r)).following_cap_mps2(obs) for r in (0.0, 1.0, 2.0)]
    assert caps[0] > caps[1] > caps[2]
    assert all(math.isfinite(c) for c in caps)
