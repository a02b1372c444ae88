"""Configuration of a headless world: road, vehicles, their start, and the clock."""

from dataclasses import dataclass, replace

from sim.fuel_models import ScoringConfig
from sim.lights import RoadConfig
from sim.params import FuelParams, VehicleParams
from sim.validation import require


@dataclass(frozen=True)
class FleetConfig:
    """Initial conditions of the vehicles, leader first.

    The paper's scenario starts three vehicles at 0, -25 and -50 m, all at 10 m/s
    (the paper does not give them; these are the reference implementation's).
    """

    initial_positions_m: tuple[float, ...] = (0.0, -25.0, -50.0)
    initial_speed_mps: float = 10.0

    def __post_init__(self):
        p = self.initial_positions_m
        require(len(p) >= 1, "initial_positions_m", "at least one position")
        require(all(a > b for a, b in zip(p, p[1:])), "initial_positions_m",
                "strictly decreasing positions, leader first", list(p))
        require(self.initial_speed_mps >= 0, "initial_speed_mps", "a number >= 0", self.initial_speed_mps)

    def with_vehicles(self, count: int) -> "FleetConfig":
        """The same fleet cut or extended to ``count`` vehicles at the last spacing."""
        require(count >= 1, "vehicles", "an integer >= 1", count)
        p = list(self.initial_positions_m)
        spacing = p[-2] - p[-1] if len(p) >= 2 else 25.0
        while len(p) < count:
            p.append(p[-1] - spacing)
        return replace(self, initial_positions_m=tuple(p[:count]))


@dataclass(frozen=True)
class WorldConfig:
    """Everything the simulator needs besides controllers and drivers.

    Attributes
    ----------
    duration_s : float
        Episode length; the paper reports fuel economy after 400 s.
    step_s : float
        Control period Delta t, also the integration step of headless episodes.
    route_light : int
        The light whose stop line ends the fixed route of docs/design.md §3.9.
    scoring : ScoringConfig
        The fuel models that score every vehicle's trace besides Eq. 2 (docs/design.md §3.10).
    """

    duration_s: float = 400.0
    step_s: float = 0.5
    route_light: int = 6
    road: RoadConfig = RoadConfig()
    vehicle: VehicleParams = VehicleParams()
    fuel: FuelParams = FuelParams()
    fleet: FleetConfig = FleetConfig()
    scoring: ScoringConfig = ScoringConfig()

    def __post_init__(self):
        require(self.step_s > 0, "step_s", "a number > 0", self.step_s)
        require(self.duration_s >= self.step_s, "duration_s", "a number >= step_s", self.duration_s)
        require(self.route_light >= 1, "route_light", "an integer >= 1", self.route_light)

    @property
    def steps(self) -> int:
        """Number of control steps in the episode."""
        return int(round(self.duration_s / self.step_s))

    @property
    def vehicles(self) -> int:
        return len(self.fleet.initial_positions_m)

    @property
    def reach_m(self) -> float:
        """Farthest position a vehicle can reach in the episode (with margin)."""
        return self.fleet.initial_positions_m[0] + self.vehicle.v_max_mps * 1.5 * self.duration_s + 1000.0
