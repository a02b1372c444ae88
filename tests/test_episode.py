"""The episode loop: determinism, the equations in its output, V2V and GLOSA's safety."""

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from assist.glosa import GlosaController
from drivermodel.synthetic import PerfectDriver
from sim.episode import run_episode
from sim.messages import Advice
from sim.world import WorldConfig
from study.episodes import run_scenario
from study.scenario import load_scenario, with_overrides
from tests.checks import assert_trajectory_obeys_the_paper

PAPER_1 = load_scenario("paper-1")


def short(scenario, duration_s=120.0, **overrides):
    return with_overrides(scenario, duration_s=duration_s, **overrides)


def test_an_episode_is_deterministic_for_a_given_seed():
    a = run_scenario(short(PAPER_1), seed=11)
    b = run_scenario(short(PAPER_1), seed=11)
    c = run_scenario(short(PAPER_1), seed=12)
    pd.testing.assert_frame_equal(a.trajectory, b.trajectory)
    assert a.vehicles == b.vehicles
    assert not a.trajectory["position_m"].equals(c.trajectory["position_m"])


def test_driver_errors_and_lights_are_common_random_numbers_across_controllers():
    base = run_scenario(short(PAPER_1, driver="markov"), seed=5)
    tuned = replace(PAPER_1, controller=replace(PAPER_1.controller, glosa=replace(PAPER_1.controller.glosa,
                                                                                     gain_per_s=0.3)))
    other = run_scenario(short(tuned, driver="markov"), seed=5)
    pd.testing.assert_frame_equal(base.lights, other.lights)
    np.testing.assert_allclose(base.trajectory["driver_error_mps2"], other.trajectory["driver_error_mps2"],
                               rtol=0, atol=1e-12)
    assert not base.trajectory["speed_mps"].equals(other.trajectory["speed_mps"])


@pytest.mark.parametrize("scenario", ["paper-1", "paper-2"])
def test_trajectory_rows_satisfy_eq1_and_eq2_exactly(scenario):
    result = run_scenario(short(load_scenario(scenario), duration_s=200.0), seed=3)
    assert len(result.trajectory) == 3 * 400
    assert_trajectory_obeys_the_paper(result.trajectory)


def test_markov_errors_stay_inside_the_paper_bins():
    result = run_scenario(short(load_scenario("paper-2"), duration_s=200.0), seed=4)
    err = result.trajectory["driver_error_mps2"]
    assert err.between(-0.5, 0.5).all() and err.std() > 0.05


@pytest.mark.parametrize("scenario", ["paper-1", "paper-2"])
@pytest.mark.parametrize("driver", ["perfect", "markov"])
def test_glosa_never_runs_a_red_light_nor_collides_over_8_seeds(scenario, driver):
    chosen = with_overrides(load_scenario(scenario), controller="glosa", driver=driver)
    crossed = 0
    for seed in range(8):
        result = run_scenario(chosen, seed)
        for m in result.vehicles:
            assert m.red_violations == 0, (seed, m)
            assert m.collisions == 0, (seed, m)
            assert m.distance_m > 3000.0, (seed, m)
        crossed += len(result.crossings)
    assert crossed >= 8 * 3 * 6  # the check is not vacuous: every vehicle crosses at least 6 lines


def test_followers_see_their_predecessor_over_v2v():
    seen = []

    class Recording(GlosaController):
        def advise(self, obs):
            seen.append((obs.vehicle, obs.step, obs.predecessor))
            return super().advise(obs)

    world = WorldConfig(duration_s=5.0)
    run_episode(world, [Recording(world.vehicle) for _ in range(3)], [PerfectDriver() for _ in range(3)], seed=0)
    for vehicle, step, message in seen:
        if vehicle == 1:
            assert message is None
        else:
            assert message.sender == vehicle - 1 and message.time_s == step * 0.5
    first_step = {v: m for v, k, m in seen if k == 0}
    assert first_step[2].position_m == 0.0 and first_step[3].position_m == -25.0


def test_a_red_light_violation_is_detected_at_the_crossing_time():
    class FullThrottle:
        def advise(self, obs):
            return Advice(control_mps2=2.0, target_speed_mps=20.0)

    world = WorldConfig(duration_s=400.0, fleet=replace(WorldConfig().fleet, initial_positions_m=(0.0,)))
    result = run_episode(world, [FullThrottle()], [PerfectDriver()], seed=1)
    assert result.vehicles[0].red_violations == (result.crossings["phase"] == "red").sum() > 0
    for row in result.crossings.itertuples():
        lights = result.lights[(result.lights["light"] == row.light) & (result.lights["start_s"] <= row.time_s)
                               & (result.lights["end_s"] > row.time_s)]
        assert lights["phase"].iloc[0] == row.phase


def test_a_collision_is_counted_when_the_follower_runs_into_the_leader():
    class Brake:
        def advise(self, obs):
            return Advice(control_mps2=-3.0 if obs.vehicle == 1 else 2.0, target_speed_mps=0.0)

    world = WorldConfig(duration_s=30.0, fleet=replace(WorldConfig().fleet, initial_positions_m=(0.0, -10.0)))
    result = run_episode(world, [Brake(), Brake()], [PerfectDriver(), PerfectDriver()], seed=0)
    assert result.vehicles[1].collisions == 1 and result.vehicles[1].min_gap_m < 0
    assert result.vehicles[0].min_gap_m is None
