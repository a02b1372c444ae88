"""Per-vehicle metrics computed from trajectories."""

import numpy as np
import pandas as pd
import pytest

from sim.metrics import count_collisions, count_stops, vehicle_metrics


def test_stops_are_counted_once_per_standstill_after_moving():
    assert count_stops(np.array([5, 3, 0.05, 0.0, 0.5, 0.05, 4, 8, 0.0])) == 2
    assert count_stops(np.array([0.0, 0.0, 0.5, 0.0])) == 0


def test_collisions_count_entries_into_overlap():
    assert count_collisions(np.array([5, 1, -0.5, -1, 2, -0.1])) == 2
    assert count_collisions(np.array([-1, -1, 3])) == 1


def test_route_time_and_fuel_end_where_the_route_line_is_crossed():
    # constant 10 m/s from 0 m, 1 ml per 0.5 s step: the 25 m line is crossed at 2.5 s
    rows = pd.DataFrame({
        "time_s": np.arange(8) * 0.5, "position_m": np.arange(8) * 5.0, "speed_mps": np.full(8, 10.0),
        "fuel_ml": np.ones(8), "gap_m": np.full(8, np.nan), "advised_control_mps2": np.zeros(8),
        "applied_control_mps2": np.full(8, 0.1), "solve_ms": np.full(8, np.nan), "scenarios": np.zeros(8), "covered_probability": np.full(8, np.nan),
        "fallback": np.zeros(8, dtype=bool), "filtered": np.zeros(8, dtype=bool)})
    crossings = pd.DataFrame({"vehicle": [], "light": [], "time_s": [], "phase": []})
    m = vehicle_metrics(1, rows, final_position_m=40.0, final_gap_m=None, crossings=crossings,
                        route_end_m=25.0, step_s=0.5)
    assert m.travel_time_s == pytest.approx(2.5)
    assert m.route_fuel_ml == pytest.approx(5.0)
    assert m.distance_m == 40.0 and m.fuel_ml == 8.0
    assert m.rms_tracking_error_mps2 == pytest.approx(0.1)
    assert m.min_gap_m is None and m.solve_ms_median is None
    unreached = vehicle_metrics(1, rows, 40.0, None, crossings, route_end_m=100.0, step_s=0.5)
    assert unreached.travel_time_s is None and unreached.route_mpg is None
