"""Scenarios: a world, a driver and a controller, read from TOML.

``paper-1`` and ``paper-2`` name the paper's two scenarios shipped in
``data/scenarios``; anything else is a path to a scenario file. The file's tables map
one-to-one onto :class:`Scenario` and its nested dataclasses (see
``data/scenarios/paper-1.toml`` for every key with its meaning).
"""

import tomllib
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path

from assist.glosa import GlosaConfig
from assist.mpc_controller import MPC_CONTROLLERS, MpcConfig
from assist.target import TargetSpeedConfig
from drivermodel.estimation import LearningConfig
from drivermodel.profile import ProfileError, load_profile
from drivermodel.synthetic import DriverConfig
from sim.validation import InvalidField, require
from sim.world import WorldConfig
from driverloop_data import resource
from study.configfile import build, read_toml
from study.errors import InputError

CONTROLLER_NAMES = ("glosa",) + MPC_CONTROLLERS
SHIPPED_SCENARIOS = ("paper-1", "paper-2")


@dataclass(frozen=True)
class ControllerConfig:
    """Which controller advises every vehicle, and the parameters of each kind.

    Attributes
    ----------
    name : str
        ``glosa`` or one of the MPC family (ideal, passive, smpc, ce, frozen, oracle).
        ``ideal`` is passive planning with a driver who makes no error.
    profile : str
        The driver model the controller plans with (a profile name or file); empty means
        the scenario driver's own bins and chain.
    learning : LearningConfig
        Estimate the driver's chain online, starting from that model as the prior.
    """

    name: str = "glosa"
    profile: str = ""
    learning: LearningConfig = LearningConfig()
    target: TargetSpeedConfig = TargetSpeedConfig()
    glosa: GlosaConfig = GlosaConfig()
    mpc: MpcConfig = MpcConfig()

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


def load_scenario(name_or_path: str, settings: tuple[str, ...] = ()) -> Scenario:
    """The scenario named ``paper-1``/``paper-2``, or read from a TOML file.

    Parameters
    ----------
    name_or_path : str
    settings : tuple of str
        ``key=value`` overrides applied to the file before it is read, with dotted keys
        (``controller.mpc.discount_per_step=0``) and TOML values (strings quoted).

    Raises
    ------
    InputError
        With a one-line message naming the file and key.
    """
    path = shipped_scenario_path(name_or_path) if name_or_path in SHIPPED_SCENARIOS else Path(name_or_path)
    if path.suffix != ".toml" and not path.exists():
        raise InputError(f"{name_or_path}: not a shipped scenario ({', '.join(SHIPPED_SCENARIOS)}) nor a TOML file")
    data = read_toml(path)
    for setting in settings:
        apply_setting(data, setting)
    source = str(path) + (f" (with --set {' '.join(settings)})" if settings else "")
    return checked(build(Scenario, data, source))


def apply_setting(data: dict, setting: str) -> None:
    """Apply one ``dotted.key=value`` override to parsed TOML (value in TOML syntax)."""
    key, sep, text = setting.partition("=")
    if not sep or not key.strip():
        raise InputError(f"--set {setting!r}: expected KEY=VALUE, e.g. controller.mpc.discount_per_step=0.2")
    try:
        value = tomllib.loads(f"value = {text.strip()}")["value"]
    except tomllib.TOMLDecodeError:
        raise InputError(f"--set {setting!r}: the value is not a TOML value (quote strings: key=\"text\")") from None
    *tables, last = key.strip().split(".")
    node = data
    for table in tables:
        node = node.setdefault(table, {})
        if not isinstance(node, dict):
            raise InputError(f"--set {setting!r}: '{table}' is not a table")
    node[last] = value


def controller_model(scenario: Scenario):
    """The bins and chain the controller plans with: its profile's, or the scenario driver's."""
    try:
        if scenario.controller.profile:
            profile = load_profile(scenario.controller.profile)
            return profile.bins, profile.chain
        return scenario.driver.model()
    except ProfileError as exc:
        raise InputError(f"controller.profile: {exc}") from None


def checked(scenario: Scenario) -> Scenario:
    """The scenario made consistent and its driver profiles read successfully.

    ``ideal`` is defined by a driver who makes no error, so its driver is ``perfect``.
    """
    if scenario.controller.name == "ideal" and scenario.driver.kind != "perfect":
        scenario = replace(scenario, driver=replace(scenario.driver, kind="perfect"))
    if scenario.controller.name == "oracle" and scenario.driver.kind == "human":
        raise InputError("controller oracle: the oracle needs a driver whose future errors are fixed in advance "
                         "(markov or perfect), not human")
    try:
        scenario.driver.model()
    except ProfileError as exc:
        raise InputError(f"driver.profile: {exc}") from None
    controller_model(scenario)
    return scenario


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
    if driver not in (None, "perfect") and ctrl.name == "ideal":
        raise InputError(f"--driver {driver}: the ideal controller is defined by a driver who makes no error; "
                         "use passive to plan without errors for an erring driver")
    return checked(replace(scenario, world=world, controller=ctrl, driver=drv))


@contextmanager
def _flag(flag: str):
    try:
        yield
    except InvalidField as exc:
        raise InputError(f"{flag}: expected {exc.expected}, got {exc.got!r}") from None
