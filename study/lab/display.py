"""What one HUD frame shows, as the participant reads it (docs/design.md §11.1).

:class:`Display` holds every number and word the HUD draws, rounded as it is drawn
(whole km/h, whole seconds, whole metres). The HUD renders it and a synthetic HUD
participant (:mod:`study.lab.participants`) perceives exactly it, never the advised
acceleration or any other number the screen does not show.
"""

from dataclasses import dataclass


@dataclass(frozen=True)
class Display:
    """One frame of the HUD as drawn.

    Attributes
    ----------
    speed_kmh : int
        The speed readout.
    advised_kmh : int or None
        The advised-speed marker and its label; ``None`` in a block without advice.
    band_low_kmh, band_high_kmh : int or None
        The tolerance band drawn on the speedometer around the marker (``None``: no band).
    preview_s : float or None
        How far ahead the marker looks (its label says "in N s"); ``None`` without advice.
    cue : str or None
        ``accelerate``, ``hold``, ``ease off`` or ``brake``; ``None`` without advice.
    light_phase : str
        ``red``, ``green`` or ``none`` (past the last light).
    light_countdown_s : int or None
        Whole seconds to the light's next switch.
    light_distance_m : int or None
        Whole metres to its stop line.
    throttle, brake : float
        The pedal bars, each in [0, 1].
    paused : bool
        A pause or device-lost panel covers the screen.
    plan_trace_kmh : tuple of int or None
        The plan's speeds traced over the next ``plan_trace_s``, evenly spaced from now
        (``None``: no trace drawn).
    plan_trace_s : float or None
        How far ahead the trace reaches (``None`` without a trace).
    """

    speed_kmh: int
    advised_kmh: int | None = None
    band_low_kmh: int | None = None
    band_high_kmh: int | None = None
    preview_s: float | None = None
    cue: str | None = None
    light_phase: str = "none"
    light_countdown_s: int | None = None
    light_distance_m: int | None = None
    throttle: float = 0.0
    brake: float = 0.0
    paused: bool = False
    plan_trace_kmh: tuple[int, ...] | None = None
    plan_trace_s: float | None = None
