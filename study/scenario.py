"""Scenarios: a world, a driver and a controller, read from TOML.

``paper-1`` and ``paper-2`` name the paper's two scenarios shipped in
``data/scenarios``; anything else is a path to a scenario file. The file's tables map
one-to-one onto :class:`Scenario` and its nested dataclasses (see
``data/scenarios/paper-1.toml`` for every key with its meaning).
"""

import hashlib
import math
import tomllib
from collections.abc import Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path

from assist.glosa import GlosaConfig
from assist.mpc_controller import MPC_CONTROLLERS, MpcConfig
from assist.target import TargetSpeedConfig
from driverloop_data import resource
from drivermodel.estimation import LearningConfig
from drivermodel.free_driving import FreeDrivingConfig
from drivermodel.profile import SHIPPED_PROFILES, ProfileError, load_profile
from drivermodel.synthetic import DriverConfig
from sim.sumo_corridor import SumoGlosaConfig
from sim.sumo_emissions import sumo_available
from sim.validation import InvalidField, require
from sim.world import WorldConfig
from study.configfile import build, check_toml_shape, read_toml
from study.errors import InputError
from study.names import NAME_FORM, NAME_PATTERN

CONTROLLER_NAMES = ("glosa",) + MPC_CONTROLLERS + ("none", "sumo-glosa")
"""Every controller: ``none`` is driving without advice (:mod:`drivermodel.free_driving`);
``sumo-glosa`` is SUMO's own GLOSA device and drivers on the corridor (:mod:`sim.sumo_corridor`)."""
SHIPPED_SCENARIOS = ("paper-1", "paper-2")

MAX_DURATION_S = 7200.0
"""Longest episode, in s (two hours of driving)."""
MIN_STEP_S = 0.01
"""Shortest control step, in s."""
MAX_VEHICLES = 50
"""Most vehicles in one episode."""
MAX_VEHICLE_STEPS = 1_000_000
"""Most vehicles x steps in one episode: its trajectory table has this many rows.

Measured with ``glosa`` (the cheapest controller): 50 vehicles for 7200 s at 0.5 s
(720,000 rows) take 31 s and peak at 0.77 GB; the MPC controllers take far longer per row.
"""
MAX_LIGHTS = 10_000
"""Most traffic lights on the road (``light_count``, or as many as the fleet can reach)."""
MAX_LIGHT_PHASES = 1_000_000
"""Most light phases drawn in an episode (lights x phases each; ``lights.csv`` has a row per phase)."""


@dataclass(frozen=True)
class ControllerConfig:
    """Which controller advises every vehicle, and the parameters of each kind.

    Attributes
    ----------
    name : str
        ``glosa``, one of the MPC family (ideal, passive, smpc, ce, frozen, oracle), or
        ``none``, the driver's own driving without advice (the control condition), or
        ``sumo-glosa``, SUMO's GLOSA device with SUMO's Krauss drivers on the same corridor
        (a peer; the scenario's driver model does not reach it). ``ideal`` is passive
        planning with a driver who makes no error.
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
    free_driving: FreeDrivingConfig = FreeDrivingConfig()
    sumo_glosa: SumoGlosaConfig = SumoGlosaConfig()

    def __post_init__(self):
        require(self.name in CONTROLLER_NAMES, "name", "one of " + ", ".join(CONTROLLER_NAMES), self.name)


@dataclass(frozen=True)
class Scenario:
    """A complete headless experiment, but for its seed.

    Besides each part's own invariants, a scenario holds these limits, so that every
    command that runs one (simulate, reproduce, sweep, session) refuses at the edge an
    episode that would never finish or not fit in memory, or whose numbers would mean
    something else than they say:

    * ``name`` is a label that can become part of a file name (:data:`study.names.NAME_PATTERN`);
    * ``world.duration_s <= 7200`` (:data:`MAX_DURATION_S`), ``world.step_s >= 0.01``
      (:data:`MIN_STEP_S`), and the step divides the duration (the summary's
      ``duration_s`` and ``mpg`` "after duration_s" are then exactly the simulated time);
    * at most 50 vehicles (:data:`MAX_VEHICLES`) and 1,000,000 vehicle-steps
      (:data:`MAX_VEHICLE_STEPS`);
    * at most 10,000 lights (:data:`MAX_LIGHTS`), phases at least one step long, and at
      most 1,000,000 light phases in the episode (:data:`MAX_LIGHT_PHASES`);
    * the fleet starts within the road's speed limits, at least a vehicle length apart,
      and ``route_light`` is a light that exists.
    """

    name: str = "custom"
    description: str = ""
    world: WorldConfig = WorldConfig()
    driver: DriverConfig = DriverConfig()
    controller: ControllerConfig = field(default_factory=ControllerConfig)

    def __post_init__(self):
        require(isinstance(self.name, str) and NAME_PATTERN.fullmatch(self.name) is not None, "name", NAME_FORM,
                self.name)
        world = self.world
        require(world.duration_s <= MAX_DURATION_S, "world.duration_s", f"a number of seconds <= {MAX_DURATION_S:g}",
                world.duration_s)
        require(world.step_s >= MIN_STEP_S, "world.step_s", f"a number of seconds >= {MIN_STEP_S:g}", world.step_s)
        require(abs(world.steps * world.step_s - world.duration_s) <= 1e-9 * world.duration_s, "world.duration_s",
                f"a whole number of steps of step_s = {world.step_s:g} s "
                f"(e.g. {world.steps * world.step_s:g} s)", world.duration_s)
        require(world.vehicles <= MAX_VEHICLES, "world.fleet.initial_positions_m", f"at most {MAX_VEHICLES} vehicles",
                world.vehicles)
        require(world.vehicles * world.steps <= MAX_VEHICLE_STEPS, "world.duration_s",
                f"at most {MAX_VEHICLE_STEPS:,} vehicle-steps (vehicles x duration_s / step_s), "
                f"not {world.vehicles} x {world.steps}", world.duration_s)
        vehicle, fleet = world.vehicle, world.fleet
        require(vehicle.v_min_mps <= fleet.initial_speed_mps <= vehicle.v_max_mps, "world.fleet.initial_speed_mps",
                f"a speed within the road's limits [{vehicle.v_min_mps:g}, {vehicle.v_max_mps:g}] m/s",
                fleet.initial_speed_mps)
        positions = fleet.initial_positions_m
        require(all(a - b >= vehicle.length_m for a, b in zip(positions, positions[1:])),
                "world.fleet.initial_positions_m",
                f"positions at least one vehicle length ({vehicle.length_m:g} m) apart", list(positions))
        road, timing = world.road, world.road.timing
        require(road.light_count == 0 or world.route_light <= road.light_count, "world.route_light",
                f"a light that exists (1..{road.light_count})", world.route_light)
        lights = road.light_count or max(1, math.ceil((world.reach_m - road.first_light_m) / road.light_spacing_m) + 1)
        reach = "" if road.light_count else f" (as many as the fleet can reach in duration_s: {world.reach_m:.0f} m)"
        require(lights <= MAX_LIGHTS, "world.road.light_count" if road.light_count else "world.road.light_spacing_m",
                f"at most {MAX_LIGHTS:,} lights on the road{reach}", road.light_count or road.light_spacing_m)
        for name in ("red_s", "green_s"):
            require(getattr(timing, name)[0] >= world.step_s, f"world.road.timing.{name}",
                    f"phases at least one control step ({world.step_s:g} s) long", list(getattr(timing, name)))
        phases = lights * 2 * (math.ceil(world.duration_s / (timing.red_s[0] + timing.green_s[0])) + 1)
        require(phases <= MAX_LIGHT_PHASES, "world.road.timing.red_s",
                f"at most {MAX_LIGHT_PHASES:,} light phases in the episode (lights x phases each), not {phases:,}",
                list(timing.red_s))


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

    Notes
    -----
    A shipped scenario is read once per set of settings and handed out again (a scenario
    is immutable, and so are the shipped files): a session checks and builds its
    protocol's blocks from them some seventy times. A file given by path is read each time.
    """
    if name_or_path in SHIPPED_SCENARIOS:
        return _shipped_scenario(name_or_path, tuple(settings))
    return _read_scenario(scenario_path(name_or_path), tuple(settings))


@lru_cache(maxsize=256)
def _shipped_scenario(name: str, settings: tuple[str, ...]) -> Scenario:
    """A shipped scenario with ``settings``, kept (a refusal is never kept)."""
    return _read_scenario(shipped_scenario_path(name), settings)


def _read_scenario(path: Path, settings: tuple[str, ...]) -> Scenario:
    data = read_toml(path)
    if "name" not in data:
        data["name"] = _name_from_file(path)
    for table in ("driver", "controller"):
        node = data.get(table)
        if isinstance(node, dict) and isinstance(node.get("profile"), str):
            node["profile"] = profile_beside(node["profile"], path.parent)
    for setting in settings:
        apply_setting(data, setting)
    shown = (setting if len(setting) <= 80 else setting[:77] + "..." for setting in settings)
    source = str(path) + (f" (with --set {' '.join(shown)})" if settings else "")
    return checked(build(Scenario, data, source), source)


def scenario_path(name_or_path: str) -> Path:
    """The file of a shipped scenario name, or the path given (which must look like a TOML file)."""
    if name_or_path in SHIPPED_SCENARIOS:
        return shipped_scenario_path(name_or_path)
    path = Path(name_or_path)
    if path.suffix != ".toml" and not path.exists():
        raise InputError(f"{name_or_path}: not a shipped scenario ({', '.join(SHIPPED_SCENARIOS)}) nor a TOML file")
    return path


def _name_from_file(path: Path) -> str:
    """The name of a scenario file without a ``name`` key: its file name without ``.toml``."""
    if NAME_PATTERN.fullmatch(path.stem) is None:
        raise InputError(f"{path}: 'name': the key is missing and the file name {path.stem!r} cannot stand in "
                         f"for it; add name = \"...\", {NAME_FORM}")
    return path.stem


def profile_beside(profile: str, folder: Path) -> str:
    """A profile named in a file in ``folder``: a shipped name as it is, a relative path from ``folder``."""
    if not profile or profile in SHIPPED_PROFILES or Path(profile).is_absolute():
        return profile
    return str(folder / profile)


def scenario_labels(scenarios: Sequence[str]) -> dict[str, str]:
    """A distinct label for each scenario of a study, for its file names and its ``scenario`` column.

    A scenario's label is its name: the file's ``name`` key or, without one, the file
    name without ``.toml``. When two different files would get the same derived name
    (``a/road.toml`` and ``b/road.toml``), each such name gets ``-`` and the first six hex
    digits of the SHA-256 of the file's resolved path, so that their rows and files stay
    apart. The same file named twice gets one label.

    Parameters
    ----------
    scenarios : sequence of str
        Shipped scenario names or scenario files, as the user gave them.

    Returns
    -------
    dict
        Label by scenario, as given.

    Raises
    ------
    InputError
        A scenario cannot be read, or two different files declare the same ``name``.
    """
    found = {}
    for scenario in dict.fromkeys(scenarios):
        path = scenario_path(scenario)
        declared = read_toml(path).get("name")
        name = load_scenario(scenario).name
        found[scenario] = (path.resolve(), name, declared is not None)
    labels = {}
    for scenario, (resolved, name, declared) in found.items():
        others = {r for r, n, _ in found.values() if n == name and r != resolved}
        if others and not declared:
            name = f"{name}-{hashlib.sha256(str(resolved).encode()).hexdigest()[:6]}"
        labels[scenario] = name
    by_label: dict[str, str] = {}
    for scenario, label in labels.items():
        earlier = by_label.setdefault(label, scenario)
        if found[earlier][0] != found[scenario][0]:
            raise InputError(f"{scenario}: 'name': {label!r} is also the name of {earlier}; "
                             "give each scenario file its own name")
    return labels


def apply_setting(data: dict, setting: str) -> None:
    """Apply one ``dotted.key=value`` override to parsed TOML (value in TOML syntax)."""
    key, sep, text = setting.partition("=")
    if not sep or not key.strip():
        raise InputError(f"--set {setting!r}: expected KEY=VALUE, e.g. controller.mpc.discount_per_step=0.2")
    check_toml_shape(setting, f"--set {setting[:60]!r}")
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


def checked(scenario: Scenario, source: str = "") -> Scenario:
    """The scenario made consistent, its driver profiles read and its fuel models computable here.

    ``ideal`` is defined by a driver who makes no error, so its driver is ``perfect``.
    ``source`` names the file in an error.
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
    if scenario.controller.name == "sumo-glosa" and not sumo_available():
        raise InputError("controller sumo-glosa: SUMO runs it, and SUMO is not installed: "
                         "pip install 'driverloop[sumo]'")
    try:
        scenario.world.scoring.check()
    except InvalidField as exc:
        raise InputError(f"{source + ': ' if source else ''}world.scoring.{exc.field}: expected {exc.expected}, "
                         f"got {exc.got!r}") from None
    return scenario


def with_overrides(scenario: Scenario, *, controller: str | None = None, driver: str | None = None,
                   vehicles: int | None = None, duration_s: float | None = None) -> Scenario:
    """The scenario with command-line overrides applied, validated like the file's values.

    Raises
    ------
    InputError
        Naming the flag whose value breaks the scenario's invariants or limits
        (:data:`MAX_DURATION_S`, :data:`MAX_VEHICLES`, :data:`MAX_VEHICLE_STEPS`, a whole
        number of steps).
    """
    world, ctrl, drv = scenario.world, scenario.controller, scenario.driver
    with _flag("--vehicles"):
        if vehicles is not None:
            require(vehicles <= MAX_VEHICLES, "vehicles", f"at most {MAX_VEHICLES} vehicles", vehicles)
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
    given = [flag for flag, value in (("--duration", duration_s), ("--vehicles", vehicles)) if value is not None]
    try:
        overridden = replace(scenario, world=world, controller=ctrl, driver=drv)
    except InvalidField as exc:
        fleet = exc.field.startswith("world.fleet.")
        flag = next((f for f in given if (f == "--vehicles") == fleet), given[0] if given else exc.field)
        raise InputError(f"{flag}: expected {exc.expected}, got {exc.got!r}") from None
    return checked(overridden)



@contextmanager
def _flag(flag: str):
    try:
        yield
    except InvalidField as exc:
        raise InputError(f"{flag}: expected {exc.expected}, got {exc.got!r}") from None
