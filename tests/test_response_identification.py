"""Identifying a driver's response to advice: delay, lag and gain, with their uncertainty."""

import math

import numpy as np
import pytest

from drivermodel.human import HumanDriver, HumanDriverConfig
from drivermodel.response import ResponseIdentifier, ResponseModel, ResponsePredictor, predicted_response, residuals
from sim.messages import DriverResponse
from tests.checks import piecewise_constant_advice

STEP_S = 0.5


def human_block(config: HumanDriverConfig, steps: int, seed: int):
    advice = piecewise_constant_advice(steps, seed)
    driver = HumanDriver(config, STEP_S, np.random.default_rng([seed, 1]))
    return advice, np.array([driver.applied_control(k, u, 10.0) for k, u in enumerate(advice)])


def identified(advice, applied, **options) -> ResponseModel:
    identifier = ResponseIdentifier(STEP_S, **options)
    for u, y in zip(advice, applied):
        identifier.update(u, y)
    return identifier.model


def assert_close_response(model: ResponseModel, delay_s: float, lag_s: float, gain: float):
    assert abs(model.delay_s - delay_s) <= STEP_S
    assert abs(model.lag_s - lag_s) <= max(0.3 * lag_s, 0.2)
    assert abs(model.gain - gain) <= 0.1


@pytest.mark.parametrize("config", [HumanDriverConfig(delay_s=1.0, lag_s=0.75, noise_mps2=0.15),
                                    HumanDriverConfig(delay_s=0.5, lag_s=1.0, noise_mps2=0.2, correlation_s=2.0)])
def test_the_delay_lag_and_gain_of_a_human_driver_are_recovered(config):
    model = identified(*human_block(config, 400, seed=7))
    assert_close_response(model, config.delay_s, config.lag_s, 1.0)
    assert model.delay_steps == round(config.delay_s / STEP_S)


def test_a_driver_without_delay_is_recovered_from_a_synthetic_arx_stream():
    a, gain = 0.6, 0.8  # lag -0.5 / ln 0.6 = 0.98 s
    advice = piecewise_constant_advice(400, seed=3)
    noise = np.random.default_rng(4).normal(0.0, 0.1, advice.size)
    lagged, applied = advice[0], []
    for u, w in zip(advice, noise):
        lagged = a * lagged + (1.0 - a) * u
        applied.append(gain * lagged + w)
    model = identified(advice, np.array(applied))
    assert_close_response(model, 0.0, -STEP_S / math.log(a), gain)


def test_the_uncertainty_shrinks_as_samples_come_in():
    advice, applied = human_block(HumanDriverConfig(), 400, seed=11)
    early, late = identified(advice[:40], applied[:40]), identified(advice, applied)
    assert late.samples > early.samples >= 20
    assert late.lag_sd_s < early.lag_sd_s and late.gain_sd < early.gain_sd
    assert late.delay_sd_s <= early.delay_sd_s


def test_the_model_is_the_identity_until_enough_samples():
    advice, applied = human_block(HumanDriverConfig(), 15, seed=1)
    model = identified(advice, applied, min_samples=20)
    assert (model.delay_s, model.lag_s, model.gain) == (0.0, 0.0, 1.0)
    assert model.response(0.0) == DriverResponse.identity()


def test_a_driver_who_applies_the_advice_exactly_has_the_identity_response():
    advice = piecewise_constant_advice(200, seed=5)
    model = identified(advice, advice)
    assert model.delay_steps == 0 and model.lag_s < 0.05 and abs(model.gain - 1.0) < 0.01


def test_a_driver_who_ignores_the_advice_has_the_smallest_gain_allowed():
    advice = piecewise_constant_advice(300, seed=6)
    model = identified(advice, np.random.default_rng(2).normal(0.0, 0.3, advice.size))
    assert model.gain == 0.2


def test_the_residuals_under_the_true_response_of_a_noiseless_human_vanish():
    config = HumanDriverConfig(delay_s=1.0, lag_s=0.75, noise_mps2=0.0)
    advice, applied = human_block(config, 100, seed=2)
    truth = ResponseModel(1.0, 0.75, 1.0, 0.0, 0.0, 0.0, 0, STEP_S)
    np.testing.assert_allclose(residuals(advice, applied, truth), 0.0, atol=1e-12)


def test_the_predictor_runs_the_lag_and_delay_forward_step_by_step():
    model = ResponseModel(0.5, 1.0, 0.9, 0.0, 0.0, 0.0, 0, STEP_S)  # d = 1, a = exp(-0.5)
    a = math.exp(-0.5)
    predictor = ResponsePredictor(max_delay_steps=4)
    assert predictor.lagged_mps2 is None
    first = predictor.advance(1.0, model)           # the advice before the first is taken as 1.0
    second = predictor.advance(-1.0, model)         # still acting on the first advice
    third = predictor.advance(-1.0, model)          # now on the second
    assert (first, second) == pytest.approx((0.9, 0.9))
    assert third == pytest.approx(0.9 * (a * 1.0 + (1.0 - a) * -1.0))
    np.testing.assert_allclose(predicted_response([1.0, -1.0, -1.0], model), [first, second, third])
    assert model.response(predictor.lagged_mps2) == DriverResponse(1, a, 0.9, third / 0.9)


def test_a_response_model_reports_itself_in_json_and_as_a_driver_response():
    model = ResponseModel(1.0, 0.75, 1.04321, 0.01, 0.031234, 0.02, 240, STEP_S)
    assert model.to_json() == {"delay_s": 1.0, "lag_s": 0.75, "gain": 1.043, "delay_sd_s": 0.01, "lag_sd_s": 0.031,
                               "gain_sd": 0.02, "samples": 240, "method": "online-output-error", "excitation": None,
                               "noise_mps2": 0.0, "noise_pole": 0.0}
    assert model.delay_steps == 2 and model.lag_factor == pytest.approx(math.exp(-0.5 / 0.75))
    assert ResponseModel.identity(STEP_S).lag_factor == 0.0
