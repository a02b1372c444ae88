"""Headless episodes from a scenario: the controllers and drivers it names, wired up."""

from collections.abc import Callable

from assist.glosa import GlosaController
from drivermodel.synthetic import make_driver
from sim.episode import EpisodeResult, run_episode
from study.scenario import Scenario


def build_controllers(scenario: Scenario, drivers: list) -> list:
    """One controller per vehicle, leader first, as the scenario names."""
    world, cfg = scenario.world, scenario.controller
    if cfg.name == "glosa":
        return [GlosaController(world.vehicle, cfg.glosa, cfg.target) for _ in drivers]
    raise ValueError(f"unknown controller {cfg.name!r}")  # Scenario validation makes this unreachable


def build_drivers(scenario: Scenario, seed: int) -> list:
    """One synthetic driver per vehicle, leader first, seeded from the episode seed."""
    world = scenario.world
    return [make_driver(scenario.driver, i + 1, seed, world.steps) for i in range(world.vehicles)]


def run_scenario(scenario: Scenario, seed: int, on_step: Callable[[int], None] | None = None) -> EpisodeResult:
    """Run one headless episode of ``scenario`` with ``seed``."""
    drivers = build_drivers(scenario, seed)
    return run_episode(scenario.world, build_controllers(scenario, drivers), drivers, seed, on_step)
