"""Fuel models beside Eq. 2: SUMO's HBEFA4 and PHEMlight5 scoring a driven trace.

The reference is SUMO's own: its test ``tests/complex/emissions/nefz_hbefa4`` gives
787,122 mg of fuel for ``HBEFA4/PC_petrol_Euro-4`` over the NEDC. The NEDC here is built
from its published definition (UN ECE R83: four elementary urban cycles and the
extra-urban cycle, piecewise linear in km/h), not from SUMO's file, so the two agree to
about 0.5% (their ramps are sampled differently), and the test allows 1%.
"""

import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import sim.fuel_models as fuel_models
from sim.fuel_models import (PETROL_DENSITY_G_PER_L, ScoringConfig, kinematic_acceleration_mps2, score_frames,
                             score_trace, score_traces)
from sim.params import FuelParams, VehicleParams
from sim.sumo_emissions import fuel_rates_mgps
from sim.vehicle import resistance_mps2
from study.cli import main
from study.scenario import shipped_scenario_path

# (seconds, km/h at the segment's end): UN ECE R83 Annex 4, Appendix 1, the speed linear within a segment.
URBAN_CYCLE = [(11, 0), (4, 15), (8, 15), (2, 10), (3, 0), (21, 0), (5, 15), (2, 15), (5, 32), (24, 32), (8, 10),
               (3, 0), (21, 0), (5, 15), (2, 15), (9, 35), (2, 35), (8, 50), (12, 50), (8, 35), (13, 35), (2, 32),
               (7, 10), (3, 0), (7, 0)]
EXTRA_URBAN_CYCLE = [(20, 0), (5, 15), (2, 15), (9, 35), (2, 35), (8, 50), (2, 50), (13, 70), (50, 70), (8, 50),
                     (69, 50), (13, 70), (50, 70), (35, 100), (30, 100), (20, 120), (10, 120), (16, 80), (8, 50),
                     (10, 0), (20, 0)]
SUMO_NEDC_HBEFA4_MG = 787_122.0


def nedc_speeds_mps() -> np.ndarray:
    """The NEDC sampled every second, 0 to 1180 s, in m/s."""
    knots_s, knots_kmh = [0.0], [0.0]
    for duration, kmh in URBAN_CYCLE * 4 + EXTRA_URBAN_CYCLE:
        knots_s.append(knots_s[-1] + duration)
        knots_kmh.append(kmh)
    return np.interp(np.arange(0.0, knots_s[-1] + 1.0), knots_s, knots_kmh) / 3.6


def applied_for(speeds_mps: np.ndarray, step_s: float, vehicle: VehicleParams) -> np.ndarray:
    """The pedal command under which forward Euler (Eq. 1) drives exactly these speeds."""
    accel = np.diff(speeds_mps) / step_s
    return accel + resistance_mps2(speeds_mps[:-1], vehicle)


def test_the_nedc_is_the_published_cycle():
    speeds = nedc_speeds_mps()
    assert len(speeds) == 1181 and speeds.max() == pytest.approx(120 / 3.6)
    assert speeds.sum() == pytest.approx(11_013, abs=1)  # R83 gives 11.007 km; its ramps round to whole seconds


def test_hbefa4_scores_the_nedc_as_sumos_own_reference():
    vehicle = VehicleParams(v_max_mps=40.0)
    speeds = nedc_speeds_mps()
    scores = score_trace(speeds[:-1], applied_for(speeds, 1.0, vehicle), 1.0, vehicle, FuelParams(),
                         ScoringConfig(models=("hbefa4",)))
    fuel_mg = scores.step_fuel_ml["hbefa4"].sum() * PETROL_DENSITY_G_PER_L
    assert fuel_mg == pytest.approx(SUMO_NEDC_HBEFA4_MG, rel=0.01)


def test_sumo_rates_are_integrated_with_the_traces_own_step():
    vehicle = VehicleParams()
    cruise = np.full(200, 12.0)
    applied = resistance_mps2(cruise, vehicle)
    models = ScoringConfig(models=("hbefa4", "phemlight5"))
    half = score_trace(cruise, applied, 0.5, vehicle, FuelParams(), models)
    whole = score_trace(cruise[:100], applied[:100], 1.0, vehicle, FuelParams(), models)
    for model in ("hbefa4", "phemlight5"):
        assert half.step_fuel_ml[model].sum() == pytest.approx(whole.step_fuel_ml[model].sum(), rel=1e-6)
        rate_mgps = fuel_rates_mgps(np.array([12.0]), np.array([0.0]), models.vehicle_class(model), 1.0)[0]
        assert half.step_fuel_ml[model].sum() == pytest.approx(rate_mgps * 100.0 / PETROL_DENSITY_G_PER_L, rel=1e-5)


def test_sumo_charges_braking_energy_that_eq2_gives_away():
    """Accelerating and braking the energy away costs more than cruising under HBEFA4 and PHEMlight5."""
    vehicle = VehicleParams()
    pulse = np.concatenate([10 + 0.05 * np.arange(100), 15 - 0.05 * np.arange(100)])
    steady = np.full(200, pulse.mean())
    models = ScoringConfig(models=("hbefa4", "phemlight5"))
    for speeds in (pulse, steady):
        speeds[-1] = speeds[-2]
    pulsed = score_trace(pulse[:-1], applied_for(pulse, 0.5, vehicle), 0.5, vehicle, FuelParams(), models)
    held = score_trace(steady[:-1], applied_for(steady, 0.5, vehicle), 0.5, vehicle, FuelParams(), models)
    for model in ("hbefa4", "phemlight5"):
        assert pulsed.step_fuel_ml[model].sum() > held.step_fuel_ml[model].sum()


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 20), st.floats(-3, 2)), min_size=1, max_size=30), st.sampled_from([0.1, 0.5]))
def test_kinematic_acceleration_is_the_euler_step_and_never_reverses(states, step_s):
    vehicle = VehicleParams()
    speeds, applied = np.array(states).T
    accel = kinematic_acceleration_mps2(speeds, applied, step_s, vehicle)
    after = np.maximum(speeds + step_s * (applied - resistance_mps2(speeds, vehicle)), 0.0)
    np.testing.assert_allclose(speeds + accel * step_s, after, atol=1e-12)


def test_eq2_scores_are_the_trajectorys_own_fuel(tmp_path):
    out = tmp_path / "sim"
    assert main(["simulate", "--scenario", "paper-1", "--duration", "60", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["fuel_classes"] == {"eq2": "eq2/paper", "hbefa4": "HBEFA4/PC_petrol_Euro-4",
                                       "phemlight5": "PHEMlight5/PC_EU4_G"}
    for vehicle in summary["vehicles"]:
        assert vehicle["mpg_eq2"] == vehicle["mpg"] and vehicle["fuel_ml_eq2"] == vehicle["fuel_ml"]
        assert vehicle["mpg_hbefa4"] < vehicle["mpg_eq2"]  # HBEFA4 idles and cruises 1.5-6.6 times Eq. 2's rate
        assert 0 < vehicle["mpg_phemlight5"] < 100


def test_without_sumo_every_sumo_column_says_not_available(tmp_path, monkeypatch):
    monkeypatch.setattr(fuel_models, "sumo_available", lambda: False)
    out = tmp_path / "sim"
    assert main(["simulate", "--scenario", "paper-1", "--duration", "20", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary["fuel_classes"]) == ["eq2"]
    for vehicle in summary["vehicles"]:
        for column in ("mpg_hbefa4", "route_mpg_hbefa4", "fuel_ml_phemlight5", "mpg_phemlight5"):
            assert vehicle[column] == "not available"


def scenario_with_scoring(tmp_path, scoring: str):
    source = shipped_scenario_path("paper-1").read_text()
    start = source.index("[world.scoring]")
    end = source.index("[driver]")
    path = tmp_path / "road.toml"
    path.write_text(source[:start] + "[world.scoring]\n" + scoring + "\n\n" + source[end:])
    return path


@pytest.mark.parametrize("scoring, named", [
    ('models = ["copert"]', "world.scoring.models"),
    ('hbefa4_class = "HBEFA4/PC_no_such_class"', "world.scoring.hbefa4_class"),
    ('phemlight5_class = "PHEMlight5/PC_EU4_X"', "world.scoring.phemlight5_class"),
    ('phemlight5_class = "HBEFA4/PC_petrol_Euro-4"', "world.scoring.phemlight5_class"),
])
def test_an_unknown_fuel_model_or_class_exits_2_naming_the_key(tmp_path, capsys, scoring, named):
    path = scenario_with_scoring(tmp_path, scoring)
    assert main(["simulate", "--scenario", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and named in err and "Traceback" not in err
    assert not (tmp_path / "out" / "summary.json").exists()


def test_asking_for_sumo_without_it_exits_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(fuel_models, "sumo_available", lambda: False)
    path = scenario_with_scoring(tmp_path, 'models = ["eq2", "phemlight5"]')
    assert main(["simulate", "--scenario", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "world.scoring.models" in err and "driverloop[sumo]" in err


def test_a_lab_blocks_frames_are_scored_by_sumo_on_tenth_second_samples_within_half_a_percent():
    vehicle, models = VehicleParams(), ScoringConfig()
    t = np.arange(0.0, 120.0, 1 / 60)
    speeds = np.clip(12 + 6 * np.sin(t / 9.0) + 2 * np.sin(t / 2.3), 0.0, None)
    speeds[-1] = speeds[-2]
    applied = applied_for(np.append(speeds, speeds[-1]), 1 / 60, vehicle)
    frames = score_frames(speeds, applied, 1 / 60, vehicle, FuelParams(), models)
    every = score_trace(speeds, applied, 1 / 60, vehicle, FuelParams(), models)
    np.testing.assert_array_equal(frames.step_fuel_ml["eq2"], every.step_fuel_ml["eq2"])
    for model in ("hbefa4", "phemlight5"):
        assert frames.step_fuel_ml[model].shape == speeds.shape
        assert frames.step_fuel_ml[model].sum() == pytest.approx(every.step_fuel_ml[model].sum(), rel=0.005)


def test_an_episodes_vehicles_scored_in_one_call_score_as_each_alone():
    vehicle, models = VehicleParams(), ScoringConfig()
    rng = np.random.default_rng(4)
    traces = [(np.abs(rng.normal(12, 4, n)), rng.uniform(-2, 2, n)) for n in (50, 80, 1)]
    together = score_traces(traces, 0.5, vehicle, FuelParams(), models)
    for (speeds, applied), batched in zip(traces, together):
        alone = score_trace(speeds, applied, 0.5, vehicle, FuelParams(), models)
        for model in models.scored():
            np.testing.assert_allclose(batched.step_fuel_ml[model], alone.step_fuel_ml[model], rtol=1e-6)
