"""Driving without advice (controller ``none``): Treiber's IDM with the lights a driver sees."""

import math

import pandas as pd
import pytest

from drivermodel.free_driving import FreeDriver, FreeDrivingConfig, idm_acceleration_mps2
from sim.lights import Phase, SpatMessage
from sim.messages import Observation, V2VMessage
from sim.params import VehicleParams
from sim.vehicle import clip_control, step
from study.cli import main
from study.episodes import run_scenario
from study.scenario import load_scenario, with_overrides

VEHICLE = VehicleParams()
CONFIG = FreeDrivingConfig()


def drive(driver: FreeDriver, position_m: float, speed_mps: float, seconds: float, spat_at=None, lead_at=None,
          step_s: float = 0.5):
    """Drive one car with ``driver`` for ``seconds``; ``spat_at(t)`` and ``lead_at(t)`` give what it sees."""
    rows = []
    for k in range(int(seconds / step_s)):
        t = k * step_s
        spat = spat_at(t) if spat_at else None
        lead = lead_at(t) if lead_at else None
        obs = Observation(1, k, t, step_s, position_m, speed_mps, spat, lead, None)
        control = clip_control(driver.advise(obs).control_mps2, VEHICLE)
        rows.append((t, position_m, speed_mps, control, spat.phase if spat else None))
        position_m, speed_mps = step(position_m, speed_mps, control, step_s, VEHICLE)
    return pd.DataFrame(rows, columns=["time_s", "position_m", "speed_mps", "control_mps2", "phase"])


def red_at(line_m: float, red_until_s: float = math.inf):
    def spat(t):
        if t < red_until_s:
            return SpatMessage(1, line_m, Phase.RED, red_until_s - t, (15.0, 40.0))
        return SpatMessage(1, line_m, Phase.GREEN, 1000.0, (40.0, 15.0))
    return spat


def test_idm_accelerates_at_a_max_from_standstill_and_holds_the_desired_speed():
    assert idm_acceleration_mps2(0.0, 20.0, math.inf, 0.0, CONFIG) == pytest.approx(CONFIG.accel_mps2)
    assert idm_acceleration_mps2(20.0, 20.0, math.inf, 0.0, CONFIG) == pytest.approx(0.0)


def test_a_driver_without_advice_stops_before_a_red_and_waits_for_green():
    rows = drive(FreeDriver(VEHICLE), 0.0, 15.0, 90.0, spat_at=red_at(250.0, red_until_s=60.0))
    waiting = rows[(rows["time_s"] > 40) & (rows["time_s"] < 60)]
    assert (waiting["speed_mps"] < 0.1).all()
    assert 250.0 - CONFIG.standstill_gap_m - 1.0 < waiting["position_m"].iloc[-1] < 250.0
    assert rows.loc[rows["position_m"] >= 250.0, "phase"].eq(Phase.GREEN).all()
    assert rows["position_m"].iloc[-1] > 300.0


def test_a_driver_goes_through_an_amber_they_cannot_stop_for_and_stops_for_one_they_can():
    def amber(line_m):
        return lambda t: (SpatMessage(1, line_m, Phase.GREEN, 3.0 - t, (40.0, 15.0)) if t < 3.0
                          else SpatMessage(1, line_m, Phase.RED, 43.0 - t, (15.0, 40.0)))
    near = drive(FreeDriver(VEHICLE), 0.0, 20.0, 4.0, spat_at=amber(40.0))  # 20^2 / (2 * 40) = 5 m/s^2 to stop
    assert near["position_m"].iloc[-1] > 40.0 and (near["control_mps2"] > 0.0).all()
    far = drive(FreeDriver(VEHICLE), 0.0, 15.0, 30.0, spat_at=amber(100.0))  # 15^2 / 200 = 1.1 m/s^2
    assert far["position_m"].max() < 100.0 and far["speed_mps"].iloc[-1] < 0.1


def test_a_red_beyond_sight_does_not_slow_the_driver():
    rows = drive(FreeDriver(VEHICLE), 0.0, 15.0, 4.0, spat_at=red_at(CONFIG.sight_m + 100.0))
    assert (rows["control_mps2"] > 0.0).all()


def test_a_driver_settles_at_the_idm_equilibrium_gap_behind_a_steady_lead():
    lead_speed = 10.0
    lead = lambda t: V2VMessage(0, t, 100.0 + lead_speed * t, lead_speed)  # noqa: E731
    rows = drive(FreeDriver(VEHICLE), 0.0, 10.0, 200.0, lead_at=lead)
    gap = 100.0 + lead_speed * rows["time_s"].iloc[-1] - rows["position_m"].iloc[-1] - VEHICLE.length_m
    equilibrium = (CONFIG.standstill_gap_m + lead_speed * CONFIG.time_gap_s) / math.sqrt(
        1.0 - (lead_speed / VEHICLE.v_max_mps) ** CONFIG.exponent)
    assert gap == pytest.approx(equilibrium, rel=0.02)
    assert rows["speed_mps"].iloc[-1] == pytest.approx(lead_speed, abs=0.05)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_driving_without_advice_crosses_no_red_and_hits_nothing_with_the_papers_driver(seed):
    scenario = with_overrides(load_scenario("paper-1"), controller="none", duration_s=300.0)
    result = run_scenario(scenario, seed)
    assert all(m.red_violations == 0 and m.collisions == 0 for m in result.vehicles)
    assert (result.crossings["phase"] == "green").all()


def test_reproduce_compares_every_controller_with_driving_without_advice(tmp_path):
    out = tmp_path / "rep"
    assert main(["reproduce", "--runs", "2", "--scenarios", "1", "--controllers", "passive,none", "--duration",
                 "200", "--workers", "1", "--out", str(out)]) == 0
    summary = pd.read_csv(out / "summary.csv")
    assert set(summary["controller"]) == {"passive", "none"}
    for column in ("mpg_eq2", "mpg_hbefa4", "mpg_phemlight5", "route_mpg_hbefa4", "travel_time_s", "distance_m"):
        assert column in summary
    report = (out / "report.md").read_text()
    assert "### paper-1: controller − none" in report and "### paper-1: controller − passive" in report
    assert "| passive | " in report.split("controller − none")[1]
