"""Planning for a driver who acts late: the advice is planned for the step it is acted on."""

import numpy as np

from assist.mpc_problem import MpcProblem, MpcWeights
from assist.smoothing import SmoothOps
from sim.episode import run_episode
from sim.params import FuelParams, VehicleParams
from study.episodes import build_controllers, build_drivers
from study.scenario import load_scenario, with_overrides

STEPS_LATE = 3


def late_driver_scenario(reaction_steps, noise_mps2=0.15, duration_s=60.0):
    settings = ('driver.kind="human"', f"driver.human.delay_s={STEPS_LATE * 0.5}", "driver.human.lag_s=1e-6",
                f"driver.human.noise_mps2={noise_mps2}", "controller.learning.enabled=true",
                f"controller.mpc.reaction_steps={reaction_steps}")
    return with_overrides(load_scenario("paper-1", settings), controller="passive", duration_s=duration_s)


def run_with_advice_log(scenario):
    drivers = build_drivers(scenario, seed=1)
    controllers = build_controllers(scenario, drivers, seed=1)
    given, advise = [], controllers[0].advise
    controllers[0].advise = lambda obs: given.append(advise(obs)) or given[-1]
    run_episode(scenario.world, controllers, drivers, seed=1)
    return controllers[0], given


def test_the_plan_keeps_to_the_advice_the_late_driver_has_yet_to_act_on():
    _, given = run_with_advice_log(late_driver_scenario(STEPS_LATE))
    assert not any(a.fallback for a in given)
    for k in range(STEPS_LATE + 1, len(given)):
        already_given = [a.control_mps2 for a in given[k - STEPS_LATE:k]]
        np.testing.assert_allclose(given[k].plan.controls_mps2[:STEPS_LATE], already_given, atol=1e-9)
        assert given[k].control_mps2 <= given[k].plan.controls_mps2[STEPS_LATE] + 1e-12  # shown: the next control


def test_a_driver_who_acts_exactly_that_late_reads_as_making_no_error():
    """Measured against the advice it is acting on, a noise-free delayed driver has no error."""
    compensated, _ = run_with_advice_log(late_driver_scenario(STEPS_LATE, noise_mps2=0.0))
    uncompensated, _ = run_with_advice_log(late_driver_scenario(0, noise_mps2=0.0))
    zero = compensated.bins.zero_bin
    for controller in (compensated, uncompensated):
        assert controller.estimator.counts.sum() >= 100
    off_zero = lambda counts: counts.sum() - counts[zero, zero]
    assert off_zero(compensated.estimator.counts) <= STEPS_LATE + 1  # only before the first advice is acted on
    assert off_zero(uncompensated.estimator.counts) > 10  # read against the current advice, the delay is error


def test_no_speed_limit_binds_the_steps_whose_advice_was_already_given():
    problem = MpcProblem(VehicleParams(), FuelParams(), MpcWeights(), SmoothOps(), 10, 0.5, 4)
    limits = problem.speed_limits(2).reshape(4, 10)  # scenario-major, as the NLP's g
    assert np.isinf(limits[:, :2]).all()
    np.testing.assert_array_equal(limits[:, 2:], VehicleParams().v_max_mps)
    np.testing.assert_array_equal(problem.speed_limits(), VehicleParams().v_max_mps)
