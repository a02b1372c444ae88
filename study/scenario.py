"""Scenarios: a world, a driver and a controller, read from TOML.

``paper-1`` and ``paper-2`` name the paper's two scenarios shipped in
``data/scenarios``; anything else is a path to a scenario file. The file's tables map
one-to-one onto :class:`Scenario` and its nested dataclasses (see
``data/scenarios/paper-1.toml`` for every key with its meaning).
"""

from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path

from assist.glosa import GlosaConfig
from assist.target import TargetSpeedConfig
from drivermodel.synthetic import DriverConfig
from sim.validation import InvalidField, require
from sim.world import WorldConfig
from driverloop_data import resource
from study.configfile import build, read_toml
from study.errors import InputError

CONTROLLER_NAMES = ("glosa",)
SHIPPED_SCENARIOS = ("paper-1", "paper-2")


@dataclass(frozen=True)
class ControllerConfig:
    """Which controller advises every vehicle, and the parameters of each kind."""

    name: str = "glosa"
    target: TargetSpeedConfig = TargetSpeedConfig()
    glosa: GlosaConfig = GlosaConfig()

    def __post_init__(self):
        require(self.name in CONTROLLER_NAMES, "name", "one of " + ", ".join(CONTROLLER_NAMES), self.name)


@dataclass(frozen=True)
class Scenario:
    """A complete headless experiment, but for its seed."""

    name: str = "custom"
    description: str = ""
    world: WorldConfig = WorldConfig()
    driver: DriverConfig = DriverConfig()
    controller: ControllerConfig = field(default_factory=ControllerConfig)


def shipped_scenario_path(name: str) -> Path:
    """Path of a shipped scenario file."""
    return Path(str(resource(f"scenarios/{name}.toml")))


def load_scenario(name_or_path: str) -> Scenario:
    """The scenario named ``paper-1``/``paper-2``, or read from a TOML file.

    Raises
    ------
    InputError
        With a one-line message naming the file and key.
    """
    path = shipped_scenario_path(name_or_path) if name_or_path in SHIPPED_SCENARIOS else Path(name_or_path)
    if path.suffix != ".toml" and not path.exists():
        raise InputError(f"{name_or_path}: not a shipped scenario ({', '.join(SHIPPED_SCENARIOS)}) nor a TOML file")
    return build(Scenario, read_toml(path), str(path))


def with_overrides(scenario: Scenario, *, controller: str | None = None, driver: str | None = None,
                   vehicles: int | None = None, duration_s: float | None = None) -> Scenario:
    """The scenario with command-line overrides applied, validated like the file's values."""
    world, ctrl, drv = scenario.world, scenario.controller, scenario.driver
    with _flag("--vehicles"):
        if vehicles is not None:
            world = replace(world, fleet=world.fleet.with_vehicles(vehicles))
    with _flag("--duration"):
        if duration_s is not None:
            world = replace(world, duration_s=duration_s)
    with _flag("--controller"):
        if controller is not None:
            ctrl = replace(ctrl, name=controller)
    with _flag("--driver"):
        if driver is not None:
            drv = replace(drv, kind=driver)
    return replace(scenario, world=world, controller=ctrl, driver=drv)


@contextmanager
def _flag(flag: str):
    try:
        yield
    except InvalidField as exc:
        raise InputError(f"{flag}: expected {exc.expected}, got {exc.got!r}") from None
