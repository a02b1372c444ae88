"""Synthetic drivers (markov, human, populations) and the Kalman estimate of applied acceleration."""

import numpy as np
import pytest

from drivermodel.chain import MarkovChain
from drivermodel.human import HumanDriver, HumanDriverConfig
from drivermodel.kalman import AccelerationFilter, applied_control, smoothed_acceleration
from drivermodel.population import draw_chains
from drivermodel.synthetic import PAPER_TRANSITION
from sim.params import VehicleParams
from study.episodes import run_scenario
from study.scenario import load_scenario, with_overrides


def responses(config, advice, step_s=0.5, seed=0):
    driver = HumanDriver(config, step_s, np.random.default_rng(seed))
    return np.array([driver.applied_control(k, a, 10.0) for k, a in enumerate(advice)])


def test_a_noiseless_human_follows_a_step_late_and_with_a_first_order_lag():
    config = HumanDriverConfig(delay_s=1.0, lag_s=0.75, noise_mps2=0.0)
    applied = responses(config, [0.0] * 4 + [1.0] * 20)
    assert np.all(applied[:6] == 0.0)  # 1 s of delay is two 0.5 s steps after the step at k = 4
    gain = 1 - np.exp(-0.5 / 0.75)
    np.testing.assert_allclose(applied[6:9], [gain, 1 - (1 - gain) ** 2, 1 - (1 - gain) ** 3])
    assert applied[-1] == pytest.approx(1.0, abs=1e-3)


def test_human_noise_has_the_stated_spread_and_correlation_time():
    config = HumanDriverConfig(delay_s=0.0, lag_s=0.5, noise_mps2=0.15, correlation_s=3.0)
    noise = responses(config, [0.0] * 40_000, seed=3)
    assert noise.std() == pytest.approx(0.15, rel=0.1)
    lag = int(3.0 / 0.5)
    assert np.corrcoef(noise[:-lag], noise[lag:])[0, 1] == pytest.approx(np.exp(-1), abs=0.08)


def test_a_human_is_seeded_and_its_errors_depend_on_the_advice():
    config = HumanDriverConfig()
    steady, changing = [0.3] * 200, list(0.8 * np.sin(np.arange(200) / 3.0))
    assert np.array_equal(responses(config, steady, seed=5), responses(config, steady, seed=5))
    err_steady = responses(config, steady, seed=5) - np.array(steady)
    err_changing = responses(config, changing, seed=5) - np.array(changing)
    assert np.std(err_changing[20:]) > 2 * np.std(err_steady[20:])


def test_a_human_driver_drives_an_mpc_episode_headless():
    scenario = with_overrides(load_scenario("paper-1"), controller="passive", driver="human", duration_s=60.0)
    result = run_scenario(scenario, seed=1)
    err = result.trajectory["driver_error_mps2"]
    assert err.std() > 0.05 and all(m.collisions == 0 and m.red_violations == 0 for m in result.vehicles)


def test_a_seeded_population_of_chains_is_scattered_around_its_population_chain():
    population = MarkovChain(np.array(PAPER_TRANSITION))
    chains = draw_chains(30, seed=1, population=population, concentration=200)
    again = draw_chains(30, seed=1, population=population, concentration=200)
    assert all(np.array_equal(a.transition, b.transition) for a, b in zip(chains, again))
    mean = np.mean([c.transition for c in chains], axis=0)
    assert np.abs(mean - population.transition).max() < 0.05
    assert len({tuple(c.transition.ravel().round(6)) for c in chains}) == 30


def test_the_kalman_filter_recovers_acceleration_from_noisy_speed():
    dt, rng = 1 / 60, np.random.default_rng(4)
    t = np.arange(0, 30, dt)
    accel = np.where(t < 10, 1.0, np.where(t < 20, 0.0, -1.5))
    speed = 5.0 + np.cumsum(accel) * dt
    measured = speed + rng.normal(0, 0.05, t.size)
    causal = AccelerationFilter(dt, speed_noise_mps=0.05, initial_speed_mps=5.0)
    estimates = np.array([causal.update(v)[1] for v in measured])
    _, smoothed = smoothed_acceleration(measured, dt, speed_noise_mps=0.05)
    steady = ((t > 2) & (t < 9)) | ((t > 12) & (t < 19)) | (t > 22)
    causal_error = np.sqrt(np.mean((estimates[steady] - accel[steady]) ** 2))
    smooth_error = np.sqrt(np.mean((smoothed[steady] - accel[steady]) ** 2))
    assert causal_error < 0.15 and smooth_error < causal_error


def test_applied_control_adds_back_drag_and_rolling_resistance():
    vehicle = VehicleParams()
    assert applied_control(20.0, 0.0, vehicle) == pytest.approx(vehicle.drag_per_mass * 400 + vehicle.rolling_mps2)
