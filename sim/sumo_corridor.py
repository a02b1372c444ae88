"""The corridor as a SUMO network, driven by SUMO's own GLOSA device: a peer on the same road.

A scenario's straight single-lane road, its lights with the seed's own schedules and its
fleet are written as SUMO files (a network made by SUMO's ``netconvert``, one static
program per light, the vehicles and a configuration), so ``sumo-gui`` can show any
driverloop scenario. :func:`run_sumo_glosa` then runs SUMO's own binary on them with every
vehicle carrying SUMO's GLOSA device (``device.glosa.*``) and driven by SUMO's Krauss
model, and reads the vehicles' trajectories back (``--fcd-output``) into an episode result
scored like every other (docs/design.md §3.11).

What SUMO and driverloop share: the road, the lights' phases, the fleet's start, the
vehicle's length and limits, the step. What is SUMO's own: the car-following model and its
driver imperfection (Krauss's ``sigma``), and the advice. The scenario's driver model
(the Markov errors) does not reach SUMO. Each light's greens are drawn inside
driverloop's greens on SUMO's step grid, so that a SUMO vehicle crossing on SUMO's green
crosses on driverloop's; the last ``yellow_s`` of each green is SUMO's yellow, during which
a Krauss driver stops if it can.
"""

import math
import tempfile
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from sim.episode import TRAJECTORY_COLUMNS, EpisodeResult, episode_result
from sim.fuel import fuel_rate_mlps
from sim.lights import Phase, Road
from sim.sumo_emissions import run_sumo_binary
from sim.validation import require
from sim.vehicle import resistance_mps2
from sim.world import WorldConfig

TIMEOUT_S = 600.0
"""Longest one call of netconvert or sumo may take."""
ROOM_M = 100.0
"""Road before the hindmost vehicle's start, so that SUMO can insert it on the first edge."""


@dataclass(frozen=True)
class SumoGlosaConfig:
    """SUMO's GLOSA device and its Krauss drivers (SUMO's own names in brackets).

    Attributes
    ----------
    range_m : float
        How far from a light the device hears it (``device.glosa.range``; SUMO's default is
        100 m). 500 m: driverloop's SPaT reaches a vehicle anywhere before the next light.
    min_speed_mps : float
        The slowest the device advises when coasting towards a red (``device.glosa.min-speed``).
    max_speedfactor : float
        How far above the limit it may advise, to reach a green (``device.glosa.max-speedfactor``).
    sigma : float
        Krauss's driver imperfection in [0, 1] (``sigma``; SUMO's default 0.5).
    tau_s : float
        Krauss's desired time headway (``tau``).
    yellow_s : float
        The end of each green that SUMO shows as yellow.
    """

    range_m: float = 500.0
    min_speed_mps: float = 5.0
    max_speedfactor: float = 1.1
    sigma: float = 0.5
    tau_s: float = 1.0
    yellow_s: float = 3.0

    def __post_init__(self):
        require(0.0 < self.range_m <= 10_000.0, "range_m", "a distance in (0, 10000] m", self.range_m)
        require(0.0 <= self.min_speed_mps <= 50.0, "min_speed_mps", "a speed in [0, 50] m/s", self.min_speed_mps)
        require(1.0 <= self.max_speedfactor <= 2.0, "max_speedfactor", "a factor in [1, 2]", self.max_speedfactor)
        require(0.0 <= self.sigma <= 1.0, "sigma", "a number in [0, 1]", self.sigma)
        require(0.0 < self.tau_s <= 10.0, "tau_s", "a time in (0, 10] s", self.tau_s)
        require(0.0 <= self.yellow_s <= 10.0, "yellow_s", "a time in [0, 10] s", self.yellow_s)


def corridor_origin_m(world: WorldConfig) -> float:
    """driverloop's position of the SUMO network's x = 0: :data:`ROOM_M` behind the hindmost car."""
    return min(world.fleet.initial_positions_m) - ROOM_M


def write_corridor(world: WorldConfig, config: SumoGlosaConfig, seed: int, folder: Path) -> Path:
    """Write the scenario's corridor for ``seed`` into ``folder`` as SUMO files; the path of
    its configuration, ``corridor.sumocfg`` (``sumo-gui -c`` shows it)."""
    folder.mkdir(parents=True, exist_ok=True)
    road = Road(world.road, seed, world.reach_m)
    origin = corridor_origin_m(world)
    edges = _write_network(world, road, origin, folder)
    _write_programs(world, road, config, folder)
    _write_fleet(world, config, edges, folder)
    configuration = ElementTree.Element("configuration")
    _add(configuration, "input", [("net-file", "corridor.net.xml"), ("route-files", "fleet.rou.xml"),
                                      ("additional-files", "programs.add.xml")])
    _add(configuration, "time", [("begin", "0"), ("end", repr(world.duration_s + world.step_s)), ("step-length", repr(world.step_s))])
    _add(configuration, "random_number", [("seed", str(seed % 2 ** 31))])
    _add(configuration, "processing", [("default.action-step-length", repr(world.step_s))])
    path = folder / "corridor.sumocfg"
    ElementTree.ElementTree(configuration).write(path, encoding="utf-8", xml_declaration=True)
    return path


def run_sumo_glosa(world: WorldConfig, config: SumoGlosaConfig, seed: int) -> EpisodeResult:
    """One episode of the corridor driven by SUMO's GLOSA device and Krauss drivers.

    The result has driverloop's trajectory columns: position, speed, the applied control
    that gives SUMO's speed change through Eq. 1, Eq. 2's fuel and the gap. The advice
    columns are NaN (SUMO's advice is internal to its device) and SUMO's driver
    imperfection is inside the applied control, so the tracking error is NaN too.

    Raises
    ------
    sim.sumo_emissions.SumoUnavailable
        Without SUMO.
    RuntimeError
        When SUMO fails or a vehicle is not on the road for the whole episode.
    """
    with tempfile.TemporaryDirectory(prefix="driverloop-corridor-") as name:
        folder = Path(name)
        configuration = write_corridor(world, config, seed, folder)
        run_sumo_binary("sumo", ["-c", str(configuration), "--fcd-output", str(folder / "fcd.xml"), "--no-step-log",
                                 "--no-warnings", "--duration-log.disable"], timeout_s=TIMEOUT_S)
        states = _read_fcd(folder / "fcd.xml", world, corridor_origin_m(world))
    return _episode(world, seed, states)


def _write_network(world: WorldConfig, road: Road, origin: float, folder: Path) -> list[str]:
    """Nodes at the road's start, each light and past the reach, one single-lane edge between
    each pair, made into a network by ``netconvert``; the edges' ids from start to end."""
    nodes, edges = ElementTree.Element("nodes"), ElementTree.Element("edges")
    stops = [("start", origin, "priority")] + [(f"L{light.index}", light.position_m, "traffic_light")
                                               for light in road.lights]
    stops.append(("end", max(world.reach_m, road.lights[-1].position_m) + ROOM_M, "priority"))
    for node_id, position, kind in stops:
        ElementTree.SubElement(nodes, "node", id=node_id, x=repr(position - origin), y="0", type=kind)
    for (a, _, _), (b, _, _) in zip(stops, stops[1:]):
        ElementTree.SubElement(edges, "edge", id=f"{a}_{b}", attrib={"from": a, "to": b}, numLanes="1",
                               speed=repr(world.vehicle.v_max_mps))
    ElementTree.ElementTree(nodes).write(folder / "corridor.nod.xml", encoding="utf-8", xml_declaration=True)
    ElementTree.ElementTree(edges).write(folder / "corridor.edg.xml", encoding="utf-8", xml_declaration=True)
    run_sumo_binary("netconvert", ["--node-files", str(folder / "corridor.nod.xml"), "--edge-files",
                                   str(folder / "corridor.edg.xml"), "--output-file", str(folder / "corridor.net.xml"),
                                   "--no-internal-links", "--no-turnarounds", "--tls.default-type", "static",
                                   "--no-warnings"], timeout_s=TIMEOUT_S)
    return [f"{a}_{b}" for (a, _, _), (b, _, _) in zip(stops, stops[1:])]


def sumo_phases(schedule: list, duration_s: float, step_s: float, yellow_s: float) -> list[tuple[str, float]]:
    """A light's SUMO program from its driverloop schedule: (state, duration_s) from time 0.

    Each green is shrunk onto the step grid (its start rounded up, its end down), so that
    SUMO's green lies inside driverloop's; its last ``yellow_s`` (at most half of it) is
    yellow. The last phase holds past the episode's end.
    """
    phases, now = [], 0.0
    for phase, start, end in schedule:
        if phase is not Phase.GREEN or end <= 0.0:
            continue
        opens = max(0.0, math.ceil(start / step_s - 1e-9) * step_s)
        closes = math.floor(end / step_s + 1e-9) * step_s
        if closes - opens < step_s:
            continue
        yellow = min(math.floor(yellow_s / step_s) * step_s, math.floor((closes - opens) / 2 / step_s) * step_s)
        if opens > now:
            phases.append(("r", opens - now))
        if closes - yellow > opens:
            phases.append(("G", closes - yellow - opens))
        if yellow > 0.0:
            phases.append(("y", yellow))
        now = closes
    phases.append(("r", math.ceil(max(duration_s - now, 0.0) / step_s) * step_s + 3600.0))
    return phases


def _write_programs(world: WorldConfig, road: Road, config: SumoGlosaConfig, folder: Path) -> None:
    """One static program per light, driverloop's phases for this seed, active from time 0."""
    additional = ElementTree.Element("additional")
    for light in road.lights:
        program = ElementTree.SubElement(additional, "tlLogic", id=f"L{light.index}", type="static",
                                         programID="driverloop", offset="0")
        ElementTree.SubElement(program, "param", key="device.glosa.range", value=repr(config.range_m))
        for state, duration in sumo_phases(light.schedule(world.duration_s + 60.0), world.duration_s,
                                           world.step_s, config.yellow_s):
            ElementTree.SubElement(program, "phase", duration=repr(duration), state=state)
    ElementTree.ElementTree(additional).write(folder / "programs.add.xml", encoding="utf-8", xml_declaration=True)


def _write_fleet(world: WorldConfig, config: SumoGlosaConfig, edges: list[str], folder: Path) -> None:
    """The fleet, leader first, at its start on the first edge, each with a GLOSA device."""
    vehicle = world.vehicle
    routes = ElementTree.Element("routes")
    kind = ElementTree.SubElement(routes, "vType", id="driverloop", carFollowModel="Krauss",
                                  length=repr(vehicle.length_m), maxSpeed=repr(vehicle.v_max_mps),
                                  accel=repr(vehicle.u_max_mps2), decel=repr(-vehicle.u_min_mps2),
                                  sigma=repr(config.sigma), tau=repr(config.tau_s), speedFactor="1",
                                  speedDev="0")
    for key, value in (("device.glosa.range", config.range_m), ("device.glosa.min-speed", config.min_speed_mps),
                       ("device.glosa.max-speedfactor", config.max_speedfactor)):
        ElementTree.SubElement(kind, "param", key=key, value=repr(value))
    origin = corridor_origin_m(world)
    ElementTree.SubElement(routes, "route", id="corridor", edges=" ".join(edges))
    for i, position in enumerate(world.fleet.initial_positions_m):
        car = ElementTree.SubElement(routes, "vehicle", id=f"v{i + 1}", type="driverloop", route="corridor",
                                     depart="0", departPos=repr(position - origin),
                                     departSpeed=repr(world.fleet.initial_speed_mps), insertionChecks="none")
        ElementTree.SubElement(car, "param", key="has.glosa.device", value="true")
    ElementTree.ElementTree(routes).write(folder / "fleet.rou.xml", encoding="utf-8", xml_declaration=True)


def _read_fcd(path: Path, world: WorldConfig, origin: float) -> dict[int, np.ndarray]:
    """Each vehicle's (position_m, speed_mps) at every step 0..steps, in driverloop's coordinates."""
    steps = world.steps
    states = {i + 1: np.full((steps + 1, 2), np.nan) for i in range(world.vehicles)}
    for _, element in ElementTree.iterparse(path):
        if element.tag != "timestep":
            continue
        k = int(round(float(element.get("time")) / world.step_s))
        if k <= steps:
            for car in element.iter("vehicle"):
                states[int(car.get("id")[1:])][k] = (float(car.get("x")) + origin, float(car.get("speed")))
        element.clear()
    for vehicle, rows in states.items():
        if np.isnan(rows).any():
            raise RuntimeError(f"SUMO did not keep vehicle {vehicle} on the corridor for the whole episode "
                               f"(missing at step {int(np.argmax(np.isnan(rows[:, 0])))})")
    return states


def _episode(world: WorldConfig, seed: int, states: dict[int, np.ndarray]) -> EpisodeResult:
    """driverloop's trajectory rows, crossings and metrics from SUMO's states."""
    road, dt, vp, n = Road(world.road, seed, world.reach_m), world.step_s, world.vehicle, world.vehicles
    times = np.arange(world.steps) * dt
    frames, crossings = [], []
    for i in range(1, n + 1):
        position, speed = states[i][:, 0], states[i][:, 1]
        applied = np.diff(speed) / dt + resistance_mps2(speed[:-1], vp)
        ahead = states[i - 1][:-1, 0] - position[:-1] - vp.length_m if i > 1 else np.full(world.steps, np.nan)
        lights = [road.next_light(p) for p in position[:-1]]
        frames.append(pd.DataFrame({
            "time_s": times, "vehicle": i, "position_m": position[:-1], "speed_mps": speed[:-1],
            "advised_control_mps2": np.nan, "applied_control_mps2": applied, "error_mps2": np.nan,
            "driver_error_mps2": np.nan, "fuel_ml": fuel_rate_mlps(speed[:-1], applied, vp, world.fuel) * dt,
            "target_speed_mps": np.nan,
            "next_light": [light.index if light else 0 for light in lights],
            "light_phase": [str(light.phase_at(t)) if light else "" for light, t in zip(lights, times)],
            "gap_m": ahead, "solve_ms": np.nan, "scenarios": 0, "covered_probability": np.nan,
            "fallback": False, "filtered": False})[list(TRAJECTORY_COLUMNS)])
        for k in range(world.steps):
            for light in road.lights_crossed(position[k], position[k + 1]):
                t = times[k] + (light.position_m - position[k]) / (position[k + 1] - position[k]) * dt
                crossings.append((i, light.index, t, str(light.phase_at(t))))
    trajectory = pd.concat(frames).sort_values(["time_s", "vehicle"], kind="stable").reset_index(drop=True)
    finals = [states[i][-1, 0] for i in range(1, n + 1)]
    gaps = [None] + [finals[i - 1] - finals[i] - vp.length_m for i in range(1, n)]
    return episode_result(seed, world, road, trajectory, sorted(crossings, key=lambda c: c[2]), [], finals, gaps)


def _add(parent, section: str, values: list[tuple[str, str]]) -> None:
    """A section of a SUMO configuration with ``<key value=.../>`` entries."""
    element = ElementTree.SubElement(parent, section)
    for key, value in values:
        ElementTree.SubElement(element, key, value=value)
