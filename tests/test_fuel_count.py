"""The gate's two counts: held-out prediction, and the closed-loop fuel each model predicts."""

import math
from dataclasses import replace

import numpy as np
import pytest

from drivermodel.bins import ErrorBins
from drivermodel.human import HumanDriver
from drivermodel.personal import PERSONAL, POPULATION, PersonalDriverModel, PlanningModel
from drivermodel.profile import load_profile, save_profile
from drivermodel.response import ResponseModel
from drivermodel.synthetic import PAPER_BINS_SCENARIO_1, PAPER_TRANSITION
from drivermodel.twin import MarkerTracker
from sim.fuel import fuel_rate_mlps, miles_per_gallon
from sim.messages import Advice, Plan
from sim.vehicle import resistance_mps2
from study.lab.fuel_count import CountSetting, FuelCount, count_fuel, modelled_mpg
from study.lab.planner import PlannerSpec, set_up_planning
from study.lab.protocol import load_protocol
from study.scenario import load_scenario, shipped_scenario_path, with_overrides
from tests.checks import piecewise_constant_advice
from tests.test_personal_driver_model import LAB_LIKE, STEP_S, drive

PAPER = ErrorBins(np.array(PAPER_BINS_SCENARIO_1))
Q = np.array(PAPER_TRANSITION)
SAMPLE_S = 0.1


def tracking(delay_s=0.3, lag_s=0.4, gain=0.8, noise_mps2=0.0, noise_pole=0.0) -> ResponseModel:
    return ResponseModel(delay_s, lag_s, gain, 0, 0, 0, 300, STEP_S, method="closed-loop-pem", noise_mps2=noise_mps2,
                         noise_pole=noise_pole)


def test_the_marker_tracker_closes_the_gap_it_saw_late_through_its_lag_with_its_gain():
    tracker = MarkerTracker(tracking(), preview_s=2.0, sample_s=SAMPLE_S, rng=np.random.default_rng(1))
    rng = np.random.default_rng(2)
    markers, speeds = rng.uniform(5, 15, 40), rng.uniform(5, 15, 40)
    commanded = [tracker.net_mps2(m, v) for m, v in zip(markers, speeds)]
    gaps, alpha, s, expected = markers - speeds, math.exp(-SAMPLE_S / 0.4), markers[0] - speeds[0], []
    for k in range(40):
        s = alpha * s + (1.0 - alpha) * gaps[max(k - 3, 0)]  # 0.3 s late at 0.1 s samples
        expected.append(0.8 / 2.0 * s)  # the gain is K times the preview
    np.testing.assert_allclose(commanded, expected, atol=1e-12)


def test_the_marker_trackers_noise_has_the_identified_spread_and_pole():
    tracker = MarkerTracker(tracking(noise_mps2=0.3, noise_pole=0.9), 2.0, SAMPLE_S, np.random.default_rng(3))
    noise = np.array([tracker.net_mps2(10.0, 10.0) for _ in range(40_000)])
    assert np.std(noise) == pytest.approx(0.3, rel=0.05)
    assert np.corrcoef(noise[:-1], noise[1:])[0, 1] == pytest.approx(0.9, abs=0.02)


def test_a_fuel_count_is_won_only_by_more_than_a_tie():
    assert FuelCount(60.0, (0, 1), (50.2, 50.0), (50.0, 50.0)).passed
    assert not FuelCount(60.0, (0, 1), (50.0, 50.0), (50.0, 50.0)).passed
    assert not FuelCount(60.0, (0, 1), (50.001, 50.0), (50.0, 50.0)).passed
    assert not FuelCount(60.0, (0, 1), (49.0, 50.9), (50.0, 50.0)).passed  # the mean counts
    assert FuelCount(60.0, (0,), (50.0,), (49.0,)).to_json() == {
        "duration_s": 60.0, "seeds": [0], "personal_mpg": [50.0], "population_mpg": [49.0], "passed": True,
        "reason": None}


@pytest.fixture(scope="module")
def setting():
    protocol = load_protocol(None)
    spec = PlannerSpec("paper-1", "personalised", protocol.population_profile, 1, protocol.planner_settings,
                       driver_response=True)
    return CountSetting(set_up_planning(spec), with_overrides(load_scenario("paper-1"), vehicles=1), 40.0, "followable", 2.0, 20.0)


class HoldingSpeed:
    """A planner whose plan holds the speed it sees: the advice is the car's resistance."""

    delay_steps = 0

    def __init__(self, vehicle):
        self.vehicle = vehicle

    def advise(self, obs, applied_mps2):
        u = float(resistance_mps2(obs.speed_mps, self.vehicle))
        times = obs.time_s + np.arange(11) * obs.step_s
        plan = Plan(times, obs.position_m + obs.speed_mps * (times - obs.time_s), np.full(11, obs.speed_mps),
                    np.full(10, u))
        return Advice(control_mps2=u, target_speed_mps=obs.speed_mps, plan=plan)


def test_a_noiseless_tracker_of_a_plan_that_holds_the_speed_makes_the_cruises_mpg(setting):
    scenario = load_scenario("paper-1")
    vehicle, fuel, v = scenario.world.vehicle, scenario.world.fuel, scenario.world.fleet.initial_speed_mps
    alone = CountSetting(setting.planning, setting.lead_scenario, 0.0, "followable", 2.0, 20.0)
    mpg = modelled_mpg(alone, HoldingSpeed(vehicle), MarkerTracker(tracking(), 2.0, SAMPLE_S,
                                                                    np.random.default_rng(0)))
    cruise = miles_per_gallon(v * 20.0, fuel_rate_mlps(v, float(resistance_mps2(v, vehicle)), vehicle, fuel) * 20.0)
    assert mpg == pytest.approx(cruise, rel=1e-6)


def test_the_fuel_count_drives_both_models_on_common_noise_and_is_reproducible(setting):
    population = load_profile(load_protocol(None).population_profile)
    model = PlanningModel(population.bins, population.chain.transition, None, None)
    late = ResponseModel(1.0, 0.5, 1.0, 0, 0, 0, 100, STEP_S)
    count = count_fuel(setting, model, late, tracking(noise_mps2=0.3, noise_pole=0.9))
    assert count.duration_s == 20.0 and len(count.personal_mpg) == len(count.population_mpg) == 2
    assert all(20.0 < x < 90.0 for x in count.personal_mpg + count.population_mpg)
    assert count_fuel(setting, model, late, tracking(noise_mps2=0.3, noise_pole=0.9)) == count
    # the population's plan does not depend on the personal response: the same drives
    other = count_fuel(setting, model, ResponseModel(0.5, 0.2, 1.0, 0, 0, 0, 100, STEP_S),
                       tracking(noise_mps2=0.3, noise_pole=0.9))
    assert other.population_mpg == count.population_mpg and other.personal_mpg != count.personal_mpg


def test_the_fuel_count_reads_no_file_once_its_planner_is_set_up(tmp_path, setting):
    protocol = load_protocol(None)
    scenario, profile = tmp_path / "road.toml", tmp_path / "population.json"
    scenario.write_text(shipped_scenario_path("paper-1").read_text())
    save_profile(load_profile(protocol.population_profile), profile)
    planning = set_up_planning(PlannerSpec(str(scenario), "personalised", str(profile), 1, protocol.planner_settings,
                                           driver_response=True))
    scenario.unlink()
    profile.unlink()
    population = load_profile(protocol.population_profile)
    model = PlanningModel(population.bins, population.chain.transition, None, None)
    late, tracker = ResponseModel(1.0, 0.5, 1.0, 0, 0, 0, 100, STEP_S), tracking(noise_mps2=0.3, noise_pole=0.9)
    count = count_fuel(replace(setting, planning=planning), model, late, tracker)
    assert count.personal_mpg and count == count_fuel(setting, model, late, tracker)  # the files' own numbers


def practised(seed: int = 1) -> PersonalDriverModel:
    """A learner whose held-out count says personal after a practice and a fresh block."""
    model = PersonalDriverModel(PAPER, Q, 10.0, STEP_S)
    driver = HumanDriver(LAB_LIKE, STEP_S, np.random.default_rng([seed, 1]))
    drive(model, driver, piecewise_constant_advice(240, [seed, 2]))
    model.end_practice()
    drive(model, driver, piecewise_constant_advice(240, [seed, 3]))
    return model


def test_the_personal_model_plans_only_while_it_wins_both_counts():
    model = practised()
    assert model.active == PERSONAL and model.planning() is not None  # held out alone (fuel not counted)
    model.record_fuel_count(False)
    assert model.active == POPULATION and model.planning() is None
    assert model.personal_model().bins is model.bins  # what the next fuel count plans with
    model.record_fuel_count(True)
    assert model.active == PERSONAL and model.planning().driver_response.delay_steps == 2


def test_a_won_fuel_count_does_not_override_a_lost_held_out_count():
    model = PersonalDriverModel(PAPER, Q, 10.0, STEP_S)
    drive(model, HumanDriver(LAB_LIKE, STEP_S, np.random.default_rng(3)), piecewise_constant_advice(100, 4))
    model.record_fuel_count(True)
    assert model.active == POPULATION and model.planning() is None


def test_the_tracking_kept_for_the_fuel_count_is_not_planned_with_under_the_followable_advice():
    model = practised()
    planned = model.planned_response
    model.identified_tracking(tracking())
    assert model.tracking_model == tracking() and model.planned_response == planned
    model.identified_in_closed_loop(tracking(delay_s=0.5))  # the planned advice plans through it
    assert model.tracking_model.delay_s == 0.5 and model.planned_response.delay_s == 0.5


def test_without_a_usable_tracking_the_count_is_lost_undriven_and_says_why(setting):
    population = load_profile(load_protocol(None).population_profile)
    model = PlanningModel(population.bins, population.chain.transition, None, None)
    response = ResponseModel(0.5, 0.3, 1.0, 0, 0, 0, 100, STEP_S)
    for tracker, why in ((None, "no tracking"), (tracking(gain=2.0), "at the bound"),
                         (tracking(gain=0.2), "at the bound")):
        count = count_fuel(setting, model, response, tracker)
        assert not count.passed and count.personal_mpg == count.population_mpg == ()
        assert why in count.reason and count.to_json()["reason"] == count.reason
    assert count_fuel(setting, model, response, tracking(gain=1.9)).reason == ""
