"""Target speed from SPaT, Eq. 4.

The target is the speed that brings the vehicle to the next stop line inside a green
window. If the light is green and the current window can still be reached, it is
v_max; otherwise it is the distance over the time until the earliest reachable green
opens, so the vehicle arrives as that green starts. The target is clipped to
[v_min, v_max].

*Reachable* means reachable from the current speed with bounded acceleration, not
only on average (docs/design.md §3.4): the earliest possible arrival must come before the
window closes, and the latest possible arrival (infinite if the vehicle can still stop)
after it opens. Windows are shrunk by a safety margin at both ends, so that a driver
who does not follow the advice exactly still crosses on green; when no window is
reachable with the margin, the windows without it are tried, so that a vehicle that can
no longer stop still goes for the green it can make.
"""

import math
from dataclasses import dataclass

from sim.lights import GreenWindow
from sim.validation import require


@dataclass(frozen=True)
class TargetSpeedConfig:
    """How the target speed judges reachability (this project's choices; the paper has none).

    Attributes
    ----------
    accel_mps2 : float
        Net acceleration assumed available when judging the earliest arrival.
    decel_mps2 : float
        Net deceleration assumed available when judging whether the vehicle can still stop.
    margin_s : float
        Each window is shrunk by this much at both ends (only at the closing end for the
        green that is showing now).
    opening_margin_s : float or None
        The margin at a window's opening end instead, the time the target arrives after a
        green opens (None: ``margin_s``; docs/design.md §3.4).
    """

    accel_mps2: float = 1.5
    decel_mps2: float = 2.5
    margin_s: float = 1.0
    opening_margin_s: float | None = None

    def __post_init__(self):
        require(self.accel_mps2 > 0, "accel_mps2", "a number > 0", self.accel_mps2)
        require(self.decel_mps2 > 0, "decel_mps2", "a number > 0", self.decel_mps2)
        require(self.margin_s >= 0, "margin_s", "a number >= 0", self.margin_s)
        require(self.opening_margin_s is None or self.opening_margin_s >= 0, "opening_margin_s", "a number >= 0",
                self.opening_margin_s)


@dataclass(frozen=True)
class Target:
    """A target speed and the green window it aims for (``None`` if none is reachable)."""

    speed_mps: float
    window: GreenWindow | None

    @property
    def crosses_now(self) -> bool:
        """True when the vehicle aims to cross in the green that is showing now."""
        return self.window is not None and self.window.opens_s <= 0.0


def earliest_arrival_s(distance_m: float, speed_mps: float, v_max_mps: float, accel_mps2: float) -> float:
    """Shortest time to cover ``distance_m``: accelerate at ``accel_mps2`` up to v_max, then cruise."""
    if distance_m <= 0.0:
        return 0.0
    v = min(speed_mps, v_max_mps)
    t_full = (v_max_mps - v) / accel_mps2
    d_full = (v + v_max_mps) / 2.0 * t_full
    if distance_m <= d_full:
        return (-v + math.sqrt(v * v + 2.0 * accel_mps2 * distance_m)) / accel_mps2
    return t_full + (distance_m - d_full) / v_max_mps


def latest_arrival_s(distance_m: float, speed_mps: float, decel_mps2: float) -> float:
    """Longest time to cover ``distance_m``: infinite if the vehicle can stop first, else braking all the way."""
    if distance_m <= 0.0:
        return 0.0
    if speed_mps * speed_mps <= 2.0 * decel_mps2 * distance_m:
        return math.inf
    return (speed_mps - math.sqrt(speed_mps * speed_mps - 2.0 * decel_mps2 * distance_m)) / decel_mps2


def target_speed(distance_m: float, speed_mps: float, windows: tuple[GreenWindow, ...], v_min_mps: float,
                 v_max_mps: float, config: TargetSpeedConfig = TargetSpeedConfig()) -> Target:
    """The Eq. 4 target speed towards a stop line ``distance_m`` ahead.

    Parameters
    ----------
    distance_m : float
        Distance to the stop line (d_iq of Eq. 4).
    speed_mps : float
        Current speed.
    windows : tuple of GreenWindow
        Green windows in seconds from now, earliest first (from the SPaT message).
    v_min_mps, v_max_mps : float
        Speed limits; the target is clipped to them.
    config : TargetSpeedConfig

    Returns
    -------
    Target
        With ``window = None`` when no window is reachable: the vehicle can no longer
        stop and cannot make any green, so the target is ``v_min`` (brake).
    """
    earliest = earliest_arrival_s(distance_m, speed_mps, v_max_mps, config.accel_mps2)
    latest = latest_arrival_s(distance_m, speed_mps, config.decel_mps2)
    # The margins are a preference: a vehicle that can make a green only without them (it can no
    # longer stop, say) still goes for that green rather than braking into a red.
    opening = config.margin_s if config.opening_margin_s is None else config.opening_margin_s
    for closing_margin, opening_margin in dict.fromkeys(((config.margin_s, opening), (0.0, 0.0))):
        for window in windows:
            opens = window.opens_s + opening_margin if window.opens_s > 0.0 else 0.0
            closes = window.closes_s - closing_margin
            if opens > closes or earliest > closes or latest < opens:
                continue
            if opens <= 0.0:
                return Target(v_max_mps, window)
            return Target(min(max(distance_m / opens, v_min_mps), v_max_mps), window)
    return Target(v_min_mps, None)
