"""Headless episodes from a scenario: the controllers and drivers it names, wired up."""

from collections.abc import Callable

import numpy as np

from assist.error_models import error_model_for
from assist.glosa import GlosaController
from assist.mpc_controller import MpcController
from drivermodel.estimation import DirichletPrior, TransitionEstimator
from drivermodel.free_driving import FreeDriver
from drivermodel.profile import ProfileError
from drivermodel.synthetic import make_driver
from sim.episode import EpisodeResult, run_episode
from sim.sumo_corridor import run_sumo_glosa
from study.errors import InputError
from study.scenario import Scenario, controller_model

TREE_STREAM = 3
"""Stream identifier of the SMPC's tree sampling in the episode seed (lights 1, drivers 2)."""


def build_controllers(scenario: Scenario, drivers: list, seed: int, model: tuple | None = None) -> list:
    """One controller per vehicle, leader first, as the scenario names.

    ``model`` is the (bins, chain) the MPC plans with, when the caller has read it already
    (a running session); otherwise it is read here (:func:`study.scenario.controller_model`).
    """
    world, cfg = scenario.world, scenario.controller
    if cfg.name == "none":
        return [FreeDriver(world.vehicle, cfg.free_driving) for _ in drivers]
    glosa = [GlosaController(world.vehicle, cfg.glosa, cfg.target) for _ in drivers]
    if cfg.name == "glosa":
        return glosa
    bins, chain = model if model is not None else controller_model(scenario)
    learning = cfg.learning
    return [
        MpcController(cfg.name, world.vehicle, world.fuel, cfg.mpc, cfg.target,
                      error_model_for(cfg.name, chain, bins, cfg.mpc.tree,
                                      np.random.default_rng([seed, TREE_STREAM, i + 1]), driver),
                      bins, world.step_s, fallback,
                      TransitionEstimator(DirichletPrior.from_matrix(chain.transition, learning.prior_strength,
                                                                     "population"), learning.forgetting)
                      if learning.enabled else None)
        for i, (driver, fallback) in enumerate(zip(drivers, glosa))]


def build_drivers(scenario: Scenario, seed: int) -> list:
    """One synthetic driver per vehicle, leader first, seeded from the episode seed."""
    world = scenario.world
    try:
        return [make_driver(scenario.driver, i + 1, seed, world.steps, world.step_s) for i in range(world.vehicles)]
    except ProfileError as exc:
        raise InputError(str(exc)) from None


def run_scenario(scenario: Scenario, seed: int, on_step: Callable[[int], None] | None = None) -> EpisodeResult:
    """Run one headless episode of ``scenario`` with ``seed`` (``sumo-glosa`` by SUMO's binary, in one call)."""
    if scenario.controller.name == "sumo-glosa":
        result = run_sumo_glosa(scenario.world, scenario.controller.sumo_glosa, seed)
        if on_step is not None:
            for k in range(scenario.world.steps):
                on_step(k)
        return result
    drivers = build_drivers(scenario, seed)
    return run_episode(scenario.world, build_controllers(scenario, drivers, seed), drivers, seed, on_step)
