"""What a synthetic participant perceives and how they read it: the display of
``delay_s`` ago (:class:`DelayedDisplay`), the light (:class:`LightRule`) and the speed
band they accept (:func:`target_band_kmh`, :func:`approach_band_kmh`).
"""

import math
from collections import deque

from sim.params import KMH_PER_MPS
from study.lab.display import Display

COUNTDOWN_MARGIN_S = 0.5
"""A red counted down in whole seconds may last half a second longer than it reads: a
participant arriving within that of the switch stops. (Their perception delay needs no
margin: the countdown and the distance they read are equally old.)"""
RELEASE_MARGIN_S = 2.0
"""A participant stopping for a red drives on again once, at the speed they are heading
for (or faster, at the speed they read), they would arrive this much after it turns
green (they braked early, or the advice slows them) ..."""
RELEASE_MIN_KMH = 15.0
"""... unless they are already slower than this: then they stop and wait."""
NEW_LIGHT_JUMP_M = 5.0
"""The drawn distance growing by more than this means the next light is shown."""


class DelayedDisplay:
    """What a participant perceives now: the display drawn ``delay_s`` ago.

    Parameters
    ----------
    delay_s : float
        Perception delay, >= 0.
    """

    def __init__(self, delay_s: float):
        self.delay_s = delay_s
        self._shown: deque[tuple[float, Display]] = deque()

    def perceive(self, time_s: float, display: Display | None) -> Display | None:
        """Note ``display`` as shown at ``time_s``; return the latest display shown at least
        ``delay_s`` ago (``None`` until there is one)."""
        if display is not None:
            self._shown.append((time_s, display))
        seen_by = time_s - self.delay_s + 1e-9
        while len(self._shown) > 1 and self._shown[1][0] <= seen_by:
            self._shown.popleft()
        if self._shown and self._shown[0][0] <= seen_by:
            return self._shown[0][1]
        return None


class LightRule:
    """Whether a participant is stopping for the light, from what the HUD draws.

    On red they stop when, at the speed they read, they would reach the stop line before
    the countdown ends (plus :data:`COUNTDOWN_MARGIN_S`) and the car can still stop at
    full brake after their delay. Once stopping they wait for green, unless, still
    driving at :data:`RELEASE_MIN_KMH` or more, they would now arrive
    :data:`RELEASE_MARGIN_S` after it even at the speed they head for. On green they
    stop when they would arrive after the countdown ends and can stop at
    ``comfort_decel_mps2``; otherwise they go on, as drivers do in the dilemma zone.

    Parameters
    ----------
    comfort_decel_mps2 : float
        The deceleration at which they start braking.
    stop_margin_m : float
        Where they aim to stand, before the stop line.
    max_decel_mps2 : float
        The car's full brake (``-u_min_mps2``): a red they cannot stop for, they run.
    delay_s : float
        Their perception delay.
    reaction_s : float
        How long their braking takes to bite after what they read (the delay and the
        pedal's response), which they allow for as the stopping sight distance does
        (AASHTO: a reaction distance plus a braking distance).
    anticipation_decel_mps2 : float or None
        Without advice, the deceleration over which they plan their approach to a light
        they stop for: they drive no faster than the speed from which slowing at it stops
        them where they aim to stand (:meth:`anticipated_kmh`), so that a gentle
        anticipator lifts off far out and a late braker keeps their speed. ``None``: no
        plan (they drive on until braking bites).
    """

    def __init__(self, comfort_decel_mps2: float, stop_margin_m: float, max_decel_mps2: float, delay_s: float,
                 reaction_s: float, anticipation_decel_mps2: float | None = None):
        self.comfort_decel_mps2, self.stop_margin_m, self.max_decel_mps2 = \
            comfort_decel_mps2, stop_margin_m, max_decel_mps2
        self.anticipation_decel_mps2 = anticipation_decel_mps2
        self.delay_s, self.reaction_s = delay_s, reaction_s
        self.stopping_for: str | None = None  # "red", "green" (a green ending before they arrive), or None
        self.approach_kmh = 0.0  # the speed they hold towards the line until they brake
        self._distance_m: float | None = None

    def update(self, display: Display, aim_kmh: float) -> bool:
        """Read a display; True while stopping for the light it shows.

        ``aim_kmh`` is the speed they are heading for. They judge their arrival at the
        faster of it and the speed read (a car pulling away will not crawl) on green, and
        when deciding to drive on towards a red they were stopping for; they decide to
        stop for a red at the speed read. Once they drive on, their arrival at the
        heading speed stays at least :data:`RELEASE_MARGIN_S` after the switch while the
        aim holds, so the decision does not flip back. From the moment they decide to stop they hold the speed they
        had then (``approach_kmh``, at most ``aim_kmh``) until they brake; in a block without advice they
        drive on at ``aim_kmh``, their own speed, until they brake (a free driver's approach to a
        standing obstacle; docs/design.md §11.1).
        """
        d, c, phase = display.light_distance_m, display.light_countdown_s, display.light_phase
        if phase not in ("red", "green") or d is None or c is None:
            self.stopping_for, self._distance_m = None, None
            return False
        if self._distance_m is not None and d > self._distance_m + NEW_LIGHT_JUMP_M:
            self.stopping_for = None  # the next light
        self._distance_m, was_stopping = d, self.stopping_for is not None
        v = display.speed_kmh / KMH_PER_MPS
        heading = max(v, aim_kmh / KMH_PER_MPS)
        arrival_s = d / v if v > 0 else math.inf
        heading_arrival_s = d / heading if heading > 0 else math.inf
        if phase == "red":
            if self.stopping_for is None:
                if arrival_s < c + COUNTDOWN_MARGIN_S and self._can_stop(display):
                    self.stopping_for = "red"
            elif display.speed_kmh >= RELEASE_MIN_KMH and heading_arrival_s > c + RELEASE_MARGIN_S:
                self.stopping_for = None
            else:
                self.stopping_for = "red"
        else:
            arrival_s = heading_arrival_s
            if self.stopping_for == "red":
                self.stopping_for = None  # it turned green: go
            if self.stopping_for is None:
                if arrival_s > c and self.required_decel_mps2(display) <= self.comfort_decel_mps2:
                    self.stopping_for = "green"
            elif arrival_s <= c:
                self.stopping_for = None  # they will make it after all
        if self.stopping_for is not None and not was_stopping:
            # advised, they hold the speed they had (the marker slows for the light); on their own, they
            # drive on at the speed they aim for until braking bites, as a free driver does (IDM)
            self.approach_kmh = aim_kmh if display.advised_kmh is None else min(float(display.speed_kmh), aim_kmh)
        return self.stopping_for is not None

    def _can_stop(self, display: Display) -> bool:
        """Whether full brake after their delay stops the car before the line."""
        v = display.speed_kmh / KMH_PER_MPS
        return v * self.delay_s + v * v / (2.0 * self.max_decel_mps2) <= display.light_distance_m

    def room_m(self, display: Display) -> float:
        """Distance left to where they aim to stand, less what the car covers at the speed
        read before their braking bites (``reaction_s``)."""
        return display.light_distance_m - self.stop_margin_m - self.reaction_s * display.speed_kmh / KMH_PER_MPS

    def required_decel_mps2(self, display: Display) -> float:
        """The constant deceleration that stops the car in the room left, v^2 / (2 room)."""
        v = display.speed_kmh / KMH_PER_MPS
        return v * v / (2.0 * max(self.room_m(display), 0.1))

    def braking_decel_mps2(self, display: Display) -> float:
        """While braking: the constant deceleration that stops the car where they aim to stand."""
        v = display.speed_kmh / KMH_PER_MPS
        return v * v / (2.0 * max(display.light_distance_m - self.stop_margin_m, 0.1))

    def anticipated_kmh(self, display: Display) -> float:
        """Without advice, the fastest speed they approach a light they stop for at: the v with
        ``v^2 / (2 a) = d - margin`` for their anticipation deceleration a (inf without one)."""
        if self.anticipation_decel_mps2 is None:
            return math.inf
        room = max(display.light_distance_m - self.stop_margin_m, 0.0)
        return math.sqrt(2.0 * self.anticipation_decel_mps2 * room) * KMH_PER_MPS

    def stop_speed_kmh(self, display: Display) -> float:
        """The fastest speed from which they still stop in time, reacting and then braking at
        ``comfort_decel_mps2``: the v with ``v t + v^2 / (2 b) = d - margin``."""
        b, t = self.comfort_decel_mps2, self.reaction_s
        room = max(display.light_distance_m - self.stop_margin_m, 0.0)
        return b * (math.sqrt(t * t + 2.0 * room / b) - t) * KMH_PER_MPS


def target_band_kmh(display: Display, cruise_kmh: float, threshold_kmh: float) -> tuple[float, float, float]:
    """The speed a participant aims for and the band they accept around it, in km/h.

    Returns ``(aim, low, high)``: the advised marker and the drawn band; the marker
    +/- ``threshold_kmh`` when no band is drawn; their own ``cruise_kmh`` +/-
    ``threshold_kmh`` without advice.
    """
    aim = cruise_kmh if display.advised_kmh is None else float(display.advised_kmh)
    if display.advised_kmh is not None and display.band_low_kmh is not None and display.band_high_kmh is not None:
        return aim, float(display.band_low_kmh), float(display.band_high_kmh)
    return aim, aim - threshold_kmh, aim + threshold_kmh


def approach_band_kmh(display: Display, cruise_kmh: float, threshold_kmh: float, light: "LightRule",
                      stopping: bool) -> tuple[float, float, float]:
    """:func:`target_band_kmh`, or while stopping for a light, the speed they approach it at
    (``light.approach_kmh``; without advice at most :meth:`LightRule.anticipated_kmh`)
    +/- ``threshold_kmh``, below the band's top."""
    aim, low, high = target_band_kmh(display, cruise_kmh, threshold_kmh)
    if not stopping:
        return aim, low, high
    hold = min(light.approach_kmh, high)
    if display.advised_kmh is None:
        hold = min(hold, light.anticipated_kmh(display))
    return hold, hold - threshold_kmh, hold + min(threshold_kmh, max(high - hold, 0.0))
