"""The followable advice's speed preview and tolerance band (docs/design.md §11.5).

The legacy HUD marks the speed the advised acceleration gives 0.5 s ahead (Eq. 1). A
person tracks a target better with a preview of where it goes: tracking gains flatten
beyond about 0.6-1.2 s of look-ahead (van der El et al., IEEE THMS 2018), and drivers
prefer a speed band to hold over a point to chase (Thoma et al.). The followable
advice therefore shows the MPC plan's expected speed ``preview_s`` ahead (1.5-3 s,
2 s by default) and around it a band: the spread of the scenarios' planned speeds at
that time (``Plan.speed_low_mps`` / ``Plan.speed_high_mps``, the 10% and 90%
quantiles), widened to at least ``MIN_HALF_BAND_MPS`` either side of the speed.
"""

import math
from dataclasses import dataclass

import numpy as np

from sim.messages import Plan
from sim.params import KMH_PER_MPS
from sim.validation import require
from study.recording.protocol import PREVIEW_RANGE_S

DEFAULT_PREVIEW_S = 2.0
MIN_HALF_BAND_KMH = 3.0
"""The band's floor, either side of the advised speed. The readout resolves 1 km/h (each
drawn edge may move 0.5 km/h by rounding), so a band must span several readout steps to
read as a range, not a number. The cue (:mod:`study.lab.cue`) lets go of accelerate or
ease off only 1 km/h (its hysteresis) inside the edges, which leaves a 4 km/h hold zone
(8 degrees of the 90 km/h dial) that a person can keep the needle in with keys or
pedals; and 3 km/h covers the 2.2 km/h (0.6 m/s) that a steady error of 0.3 m/s² (the
paper's outer bin) adds up to over the default 2 s preview."""
MIN_HALF_BAND_MPS = MIN_HALF_BAND_KMH / KMH_PER_MPS
TRACE_POINTS = 11
"""Points of the plan's trace (:func:`plan_trace`): every 0.5 s over the longest, 5 s."""


@dataclass(frozen=True)
class Preview:
    """What the followable advice shows: a speed ahead and a band around it.

    Attributes
    ----------
    speed_mps : float
        The plan's expected speed ``preview_s`` from now (the marker), >= 0.
    band_low_mps, band_high_mps : float
        The tolerance band drawn on the speedometer; it contains ``speed_mps``.
    preview_s : float
        How far ahead the speed is taken (the label's "in N s").
    """

    speed_mps: float
    band_low_mps: float
    band_high_mps: float
    preview_s: float

    def __post_init__(self):
        require(math.isfinite(self.speed_mps) and self.speed_mps >= 0, "speed_mps", "a finite speed >= 0",
                self.speed_mps)
        require(0 <= self.band_low_mps <= self.speed_mps <= self.band_high_mps, "band_low_mps, band_high_mps",
                "a band 0 <= low <= speed <= high", (self.band_low_mps, self.speed_mps, self.band_high_mps))
        require(self.preview_s > 0, "preview_s", "a number > 0", self.preview_s)


def advice_preview(plan: Plan, now_s: float, preview_s: float = DEFAULT_PREVIEW_S,
                   min_half_band_mps: float = MIN_HALF_BAND_MPS) -> Preview:
    """The plan's advised speed ``preview_s`` ahead and its tolerance band.

    The advised speed is the plan's ``advised_speeds_mps`` where it has them (a plan
    through a driver's response: what the advice asks for, which the car lags), else its
    expected speeds; the band is the scenarios' spread about the expected speed, carried
    onto it.

    Parameters
    ----------
    plan : Plan
        The MPC's plan; ``times_s`` are absolute times. ``speed_low_mps`` and
        ``speed_high_mps`` (the scenarios' 10% and 90% planned speeds), when not
        ``None``, give the band's spread.
    now_s : float
        The current time (the frame's, not the plan's start).
    preview_s : float
        Look-ahead in ``PREVIEW_RANGE_S``.
    min_half_band_mps : float
        The band reaches at least this far either side of the speed (less only where
        it is clamped at 0).

    Returns
    -------
    Preview
        The speed at ``now_s + preview_s`` linearly interpolated on the plan (held at
        the plan's last state beyond its end, at its first before its start; clamped at
        0), and the band ``[min(low, v - floor), max(high, v + floor)]`` with ``low`` and
        ``high`` interpolated the same way (``v`` itself without a spread).
    """
    low_s, high_s = PREVIEW_RANGE_S
    require(low_s <= preview_s <= high_s, "preview_s", f"a look-ahead in [{low_s}, {high_s}] s", preview_s)
    require(min_half_band_mps >= 0, "min_half_band_mps", "a number >= 0", min_half_band_mps)
    require(math.isfinite(now_s), "now_s", "a finite time", now_s)
    at_s = now_s + preview_s
    expected = float(np.interp(at_s, plan.times_s, plan.speeds_mps))
    speed = expected if plan.advised_speeds_mps is None else float(np.interp(at_s, plan.times_s,
                                                                             plan.advised_speeds_mps))
    return _with_band(plan, at_s, max(speed, 0.0), preview_s, min_half_band_mps)


def planned_marker(plan: Plan, now_s: float, preview_s: float = DEFAULT_PREVIEW_S,
                   min_half_band_mps: float = MIN_HALF_BAND_MPS) -> Preview:
    """The planned advice's marker (docs/design.md §11.7): the drawn speed the plan decided,
    moving linearly from one control step's marker to the next, and the band of
    :func:`advice_preview`.

    ``plan.advised_speeds_mps`` are the plan's markers, one per control step from
    ``plan.times_s[0]`` (a plan of the marker formulation, ``assist.mpc_problem``); its
    participant closes the gap to them in ``preview_s``, so the band is the scenarios'
    spread ``preview_s`` ahead, carried onto the marker. Before the plan's first time its
    first marker is drawn, beyond its last its last. (Held through each step instead, the
    marker jumped every 0.5 s, and 4 pedal participants made 1.0 mpg less under the
    passive advice, docs/findings.md.)
    """
    require(plan.advised_speeds_mps is not None, "plan.advised_speeds_mps", "the plan's markers", None)
    require(math.isfinite(now_s), "now_s", "a finite time", now_s)
    marker = float(np.interp(now_s, plan.times_s, plan.advised_speeds_mps))
    return _with_band(plan, now_s + preview_s, max(marker, 0.0), preview_s, min_half_band_mps)


def _with_band(plan: Plan, at_s: float, speed: float, preview_s: float, min_half_band_mps: float) -> Preview:
    """``speed`` with the scenarios' spread at ``at_s`` about the expected speed carried onto it, at
    least ``min_half_band_mps`` either side (clamped at 0)."""
    expected = float(np.interp(at_s, plan.times_s, plan.speeds_mps))
    low = high = speed
    if plan.speed_low_mps is not None and plan.speed_high_mps is not None:  # the spread about the expected speed
        low = speed + float(np.interp(at_s, plan.times_s, plan.speed_low_mps)) - expected
        high = speed + float(np.interp(at_s, plan.times_s, plan.speed_high_mps)) - expected
    return Preview(speed_mps=speed, band_low_mps=max(min(low, speed - min_half_band_mps), 0.0),
                   band_high_mps=max(high, speed + min_half_band_mps), preview_s=float(preview_s))


def plan_trace(plan: Plan, now_s: float, span_s: float, points: int = TRACE_POINTS) -> np.ndarray:
    """The speeds the plan asks for over the next ``span_s`` (docs/design.md §11.5).

    At ``now_s + linspace(0, span_s, points)``, the plan's ``advised_speeds_mps`` where it
    has them (the markers of the planned advice, or what a plan through a driver's response
    asks for), else its expected speeds: the curve whose point ``preview_s`` ahead is the
    followable marker, and whose first point is the planned marker. Linearly interpolated,
    held beyond the plan's ends, clamped at 0.
    """
    require(math.isfinite(now_s), "now_s", "a finite time", now_s)
    require(span_s > 0 and points >= 2, "span_s", "a duration > 0 over at least 2 points", span_s)
    speeds = plan.speeds_mps if plan.advised_speeds_mps is None else plan.advised_speeds_mps
    return np.maximum(np.interp(now_s + np.linspace(0.0, span_s, points), plan.times_s, speeds), 0.0)
