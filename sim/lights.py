"""The road's traffic lights, their schedules, and the SPaT messages they broadcast."""

import bisect
import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from sim.validation import require

# Stream identifiers for seeding: every random component draws from its own stream of
# the episode seed, so that the lights are the same whatever the drivers or controllers.
LIGHT_STREAM = 1


class Phase(StrEnum):
    """Signal phase. There is no amber phase in the paper's model."""

    RED = "red"
    GREEN = "green"


@dataclass(frozen=True)
class GreenWindow:
    """An interval in which the stop line may be crossed, in seconds from now.

    ``opens_s <= 0`` means the light is green now; ``closes_s`` is ``inf`` when the
    SPaT message does not tell when this green ends.
    """

    opens_s: float
    closes_s: float


@dataclass(frozen=True)
class SpatMessage:
    """Signal Phase and Timing of one light, as broadcast over V2I.

    Attributes
    ----------
    light : int
        Index of the light along the road, 1 for the first.
    stop_line_m : float
        Position of the stop line on the road.
    phase : Phase
        The current phase.
    time_to_change_s : float
        Time until the current phase ends.
    next_durations_s : tuple of float
        Durations of the two phases after the current one.
    """

    light: int
    stop_line_m: float
    phase: Phase
    time_to_change_s: float
    next_durations_s: tuple[float, float]

    def green_windows(self) -> tuple[GreenWindow, ...]:
        """The green windows this message announces, earliest first.

        With the current phase and the next two known, there are always two windows:
        the current or next green, and the one after (open-ended when the message
        stops short of its end).
        """
        r = self.time_to_change_s
        d1, d2 = self.next_durations_s
        if self.phase is Phase.GREEN:
            return (GreenWindow(0.0, r), GreenWindow(r + d1, r + d1 + d2))
        return (GreenWindow(r, r + d1), GreenWindow(r + d1 + d2, math.inf))


@dataclass(frozen=True)
class LightTiming:
    """Ranges of the red and green durations, each drawn anew every cycle (uniform)."""

    red_s: tuple[float, float] = (37.0, 43.0)
    green_s: tuple[float, float] = (12.0, 17.0)

    def __post_init__(self):
        for name in ("red_s", "green_s"):
            lo, hi = getattr(self, name)
            require(0 < lo <= hi, name, "[low, high] with 0 < low <= high", [lo, hi])


class TrafficLight:
    """A fixed-position light whose cycles start with red.

    Each cycle's red and green durations are drawn anew from ``timing``; the light starts
    at a uniformly random point of its first cycle. The schedule is extended lazily from
    the light's own random stream, so it does not depend on when or how often it is asked.

    Parameters
    ----------
    index : int
        1 for the first light on the road.
    position_m : float
        Position of the stop line.
    timing : LightTiming
    rng : numpy.random.Generator
        The light's own stream.
    """

    def __init__(self, index: int, position_m: float, timing: LightTiming, rng: np.random.Generator):
        self.index = index
        self.position_m = position_m
        self._timing = timing
        self._rng = rng
        red, green = self._draw_cycle()
        start = -float(rng.uniform(0.0, red + green))
        # _switch_s[i] is when phase i starts; even i are red, odd i green.
        self._switch_s = [start, start + red, start + red + green]

    def _draw_cycle(self) -> tuple[float, float]:
        red = float(self._rng.uniform(*self._timing.red_s))
        green = float(self._rng.uniform(*self._timing.green_s))
        return red, green

    def _extend_past(self, time_s: float, extra_phases: int = 0) -> None:
        """Draw cycles until phase boundaries are known ``extra_phases`` beyond ``time_s``."""
        while True:
            i = bisect.bisect_right(self._switch_s, time_s) - 1
            if i + 1 + extra_phases < len(self._switch_s):
                return
            red, green = self._draw_cycle()
            last = self._switch_s[-1]
            self._switch_s.extend((last + red, last + red + green))

    def _phase_index(self, time_s: float, extra_phases: int = 0) -> int:
        self._extend_past(time_s, extra_phases)
        return bisect.bisect_right(self._switch_s, time_s) - 1

    def phase_at(self, time_s: float) -> Phase:
        """The phase at ``time_s``; a phase holds on ``[start, end)``."""
        return Phase.RED if self._phase_index(time_s) % 2 == 0 else Phase.GREEN

    def spat(self, time_s: float) -> SpatMessage:
        """The SPaT message this light broadcasts at ``time_s``."""
        i = self._phase_index(time_s, extra_phases=2)
        s = self._switch_s
        return SpatMessage(
            light=self.index,
            stop_line_m=self.position_m,
            phase=Phase.RED if i % 2 == 0 else Phase.GREEN,
            time_to_change_s=s[i + 1] - time_s,
            next_durations_s=(s[i + 2] - s[i + 1], s[i + 3] - s[i + 2]),
        )

    def schedule(self, until_s: float) -> list[tuple[Phase, float, float]]:
        """Every phase from the first cycle's start up to ``until_s``: (phase, start_s, end_s)."""
        last = self._phase_index(until_s)
        s = self._switch_s
        return [(Phase.RED if i % 2 == 0 else Phase.GREEN, s[i], s[i + 1]) for i in range(last + 1)]


@dataclass(frozen=True)
class RoadConfig:
    """A single-lane road with evenly spaced lights.

    ``light_count = 0`` places as many lights as a vehicle could reach in the episode.
    """

    first_light_m: float = 500.0
    light_spacing_m: float = 500.0
    light_count: int = 0
    timing: LightTiming = LightTiming()

    def __post_init__(self):
        require(self.light_spacing_m > 0, "light_spacing_m", "a number > 0", self.light_spacing_m)
        require(self.light_count >= 0, "light_count", "an integer >= 0", self.light_count)


class Road:
    """The lights of one episode, seeded from the episode seed only.

    Parameters
    ----------
    config : RoadConfig
    seed : int
        Episode seed; light ``q`` draws from stream ``(seed, LIGHT_STREAM, q)``.
    reach_m : float
        Farthest position any vehicle can reach; used when ``light_count`` is 0.
    """

    def __init__(self, config: RoadConfig, seed: int, reach_m: float):
        count = config.light_count or max(1, math.ceil((reach_m - config.first_light_m) / config.light_spacing_m) + 1)
        self.lights = tuple(
            TrafficLight(q, config.first_light_m + (q - 1) * config.light_spacing_m, config.timing,
                         np.random.default_rng([seed, LIGHT_STREAM, q]))
            for q in range(1, count + 1)
        )
        self._positions = [light.position_m for light in self.lights]

    def next_light(self, position_m: float) -> TrafficLight | None:
        """The first light whose stop line is still ahead (a line at ``position_m`` is passed)."""
        i = bisect.bisect_right(self._positions, position_m)
        return self.lights[i] if i < len(self.lights) else None

    def light_to_plan_for(self, position_m: float, speed_mps: float, time_s: float,
                          look_past_s: float) -> TrafficLight | None:
        """The light whose SPaT a plan should work towards (docs/design.md §3.4).

        The next light (:meth:`next_light`), unless the car will have crossed it on the
        green showing now within ``look_past_s`` at its speed, and with time to spare: the
        green lasts at least twice that arrival time, so that the car still crosses on
        green at half its speed. Then the light after it: a plan towards a green it is
        about to cross asks for v_max (Eq. 4) up to the line, and, drawn ``preview_s``
        ahead, past it, where the light after may already ask to slow down. With
        ``look_past_s = 0`` (the paper's scenarios) always the next light.
        """
        light = self.next_light(position_m)
        if light is None or look_past_s <= 0.0 or speed_mps <= 0.0:
            return light
        spat = light.spat(time_s)
        arrival_s = (spat.stop_line_m - position_m) / speed_mps
        if spat.phase is Phase.GREEN and arrival_s <= look_past_s and spat.time_to_change_s >= 2.0 * arrival_s:
            return self.next_light(spat.stop_line_m) or light
        return light

    def lights_crossed(self, before_m: float, after_m: float) -> list[TrafficLight]:
        """Lights whose stop lines lie in ``(before_m, after_m]``."""
        lo = bisect.bisect_right(self._positions, before_m)
        hi = bisect.bisect_right(self._positions, after_m)
        return list(self.lights[lo:hi])
