"""What the HUD shows of the advice: the marker, its band and the cue (docs/design.md §11.5).

Two ways of showing the same advice u(k):

* ``followable``: the marker is the plan's expected speed ``preview_s`` ahead of the
  frame's time, with the spread of the scenarios' speeds as a band
  (:func:`study.lab.preview.advice_preview`), and the cue says where the speed the car
  heads for is against the band, with hysteresis (:class:`study.lab.cue.Cue`,
  :meth:`AdviceShown.cue_at`). The plan is the one in use: a
  late solve keeps the previous plan, whose times are absolute, so the preview reads it
  at the right time without shifting it. A fallback advice without a plan previews the
  speed that holding u(k) for ``preview_s`` gives (Eq. 1). An advice the safety layer
  capped below the plan's control (docs/design.md §8) shows the plan lowered by the speed
  the cap takes away in this step, ``step_s`` times the cut (the later steps are planned
  again, capped or not). Showing the plan itself let participants close up on the car
  ahead while the capped advice said brake, step after step; showing the capped control
  held for the whole preview overstated it (the cap is a feedback law that eases as the
  gap opens) and made participants brake hard.
* ``legacy``: the marker is the speed u(k) gives after one control step (Eq. 1), held
  through the step, without a band; the cue is the applied control against u(k)
  (:func:`study.lab.cue.legacy_cue`).
* ``planned``: the marker is the plan's own decision, the drawn speeds of the control
  steps, moving linearly from one to the next (``assist.mpc_problem``'s marker
  formulation, docs/design.md §11.7), with the band
  and cue of the followable advice (:func:`study.lab.preview.planned_marker`). A capped
  advice's marker is already the plan's first (the controller lowers it), and a fallback
  without a plan draws the marker whose nominal command is u(k): the speed that holding
  u(k) for ``preview_s`` gives, as the followable fallback previews.
"""

from dataclasses import dataclass

import numpy as np

from drivermodel.excitation import Multisine
from sim.messages import Plan
from sim.params import VehicleParams
from sim.validation import require
from sim.vehicle import speed_after_holding_mps
from study.lab.cue import Cue, ease_off_or_brake, legacy_cue
from study.lab.preview import Preview, advice_preview, plan_trace, planned_marker


@dataclass(frozen=True)
class Shown:
    """The advised speed drawn on the speedometer (all ``None`` without advice).

    Attributes
    ----------
    speed_mps : float or None
        The marker.
    band_low_mps, band_high_mps : float or None
        The tolerance band (``None`` for the legacy advice).
    preview_s : float or None
        How far ahead the marker looks (``None`` for the legacy advice).
    """

    speed_mps: float | None = None
    band_low_mps: float | None = None
    band_high_mps: float | None = None
    preview_s: float | None = None

    def preview(self) -> Preview | None:
        """The followable advice as the cue reads it; ``None`` without a band."""
        if self.speed_mps is None or self.band_low_mps is None or self.band_high_mps is None:
            return None
        return Preview(self.speed_mps, self.band_low_mps, self.band_high_mps, self.preview_s)


def lowered_by_cap(plan: Plan, time_s: float, cut_mps2: float, step_s: float) -> Plan:
    """``plan`` with every speed from ``time_s`` on lowered by what a control ``cut_mps2`` lower
    over one step of ``step_s`` takes away (linearly within the step, then all of it), >= 0."""
    lost = cut_mps2 * step_s * np.clip((plan.times_s - time_s) / step_s, 0.0, 1.0)
    lower = lambda speeds: None if speeds is None else np.maximum(np.asarray(speeds) - lost, 0.0)
    return Plan(plan.times_s, plan.positions_m, lower(plan.speeds_mps), plan.controls_mps2,
                speed_low_mps=lower(plan.speed_low_mps), speed_high_mps=lower(plan.speed_high_mps),
                advised_speeds_mps=lower(plan.advised_speeds_mps))


def nearer_the_needle(speeds_mps, speed_mps: float, share: float):
    """``speeds_mps`` drawn ``share`` of the way from the needle at ``speed_mps`` to them (clamped at 0)."""
    return np.maximum(speed_mps + share * (np.asarray(speeds_mps, dtype=float) - speed_mps), 0.0)


def drawn_share(preview: Preview, speed_mps: float, share: float) -> Preview:
    """``preview`` drawn ``share`` of the way from the needle at ``speed_mps`` to its marker, the
    band moved with the marker (clamped at 0).

    A marker the plan's speed ``preview_s`` ahead asks a person to close the whole gap in
    that time; drawn nearer the needle it asks them to close it at ``share`` of that rate,
    the gain a flight director lowers for a pilot who would otherwise overshoot
    (docs/design.md §11.5)."""
    marker = float(nearer_the_needle(preview.speed_mps, speed_mps, share))
    moved = marker - preview.speed_mps
    return Preview(marker, max(preview.band_low_mps + moved, 0.0), max(preview.band_high_mps + moved, marker),
                   preview.preview_s)


class AdviceShown:
    """The advice of one block as the HUD shows it.

    Parameters
    ----------
    mode : str
        ``followable``, ``planned`` or ``legacy``.
    preview_s : float
        The followable marker's look-ahead.
    vehicle : VehicleParams
    step_s : float
        The control step (the legacy marker's look-ahead).
    excitation : Multisine, optional
        A known signal added to the marker, held inside its band (docs/design.md §11.8).
    share : float
        The followable marker is drawn this share, in (0, 1], of the way from the needle
        to the plan's speed ``preview_s`` ahead, its band carried along (1: the plan's
        speed; docs/design.md §11.5).
    """

    def __init__(self, mode: str, preview_s: float, vehicle: VehicleParams, step_s: float,
                 excitation: Multisine | None = None, share: float = 1.0):
        require(0 < share <= 1, "share", "a share in (0, 1]", share)
        self.mode, self.preview_s, self.vehicle, self.step_s = mode, preview_s, vehicle, step_s
        self.excitation, self.share = excitation, share
        self.cue = Cue()
        self.control: float | None = None
        self.plan: Plan | None = None
        self.legacy_speed_mps: float | None = None

    def begin_step(self, control_mps2: float | None, plan: Plan | None, speed_mps: float, time_s: float,
                   cap_cut_mps2: float = 0.0) -> Shown:
        """Take the step's advice u(k) and the plan in use; returns what the step starts showing.

        Parameters
        ----------
        control_mps2 : float or None
            u(k); ``None`` without advice.
        plan : Plan or None
            The plan in use (``None``: a fallback advice; the followable marker then
            previews holding u(k)).
        speed_mps, time_s : float
            The car's speed and the time at the step's start.
        cap_cut_mps2 : float
            How far the safety layer lowered u(k) below the plan's control (0: not at all).
        """
        self.control = control_mps2
        if control_mps2 is None:
            self.plan = self.legacy_speed_mps = None
            return Shown()
        self.legacy_speed_mps = speed_after_holding_mps(speed_mps, control_mps2, self.step_s, self.vehicle)
        if plan is not None and cap_cut_mps2 > 0 and self.mode == "followable":
            plan = lowered_by_cap(plan, time_s, cap_cut_mps2, self.step_s)
        if plan is None:
            ahead = speed_after_holding_mps(speed_mps, control_mps2, self.preview_s, self.vehicle)
            plan = Plan(np.array([time_s, time_s + self.preview_s]), np.zeros(2), np.array([speed_mps, ahead]),
                        np.array([control_mps2]), advised_speeds_mps=np.array([ahead, ahead])
                        if self.mode == "planned" else None)
        self.plan = plan
        return self.at(time_s, speed_mps)

    def at(self, time_s: float, speed_mps: float) -> Shown:
        """The marker (and band) at ``time_s`` with the car at ``speed_mps``: the followable one
        moves with the frame's time (and, at a ``share`` below 1, with the needle)."""
        if self.control is None:
            return Shown()
        if self.mode != "legacy":
            shown = advice_preview if self.mode == "followable" else planned_marker
            p = shown(self.plan, time_s, self.preview_s)
            if self.mode == "followable" and self.share != 1.0:
                p = drawn_share(p, speed_mps, self.share)
            speed = p.speed_mps
            if self.excitation is not None:
                speed = min(max(speed + self.excitation_at(time_s), p.band_low_mps), p.band_high_mps)
            return Shown(speed, p.band_low_mps, p.band_high_mps, p.preview_s)
        return Shown(self.legacy_speed_mps)

    def trace_at(self, time_s: float, speed_mps: float, span_s: float) -> tuple[float, ...] | None:
        """The plan's speeds over the next ``span_s`` as the HUD traces them (``None``: no trace).

        The plan in use (lowered by the cap's cut, as the marker is), at
        :data:`study.lab.preview.TRACE_POINTS` evenly spaced times from now
        (:func:`study.lab.preview.plan_trace`); the followable advice's drawn, like its
        marker, ``share`` of the way from the needle, so that the trace passes through the
        marker ``preview_s`` ahead. The legacy advice has no plan to trace.
        """
        if self.control is None or self.mode == "legacy" or span_s <= 0:
            return None
        speeds = plan_trace(self.plan, time_s, span_s)
        if self.mode == "followable":
            speeds = nearer_the_needle(speeds, speed_mps, self.share)
        return tuple(float(x) for x in speeds)

    def excitation_at(self, time_s: float) -> float:
        """The known signal added to the marker at ``time_s`` (0 without one or without advice)."""
        if self.excitation is None or self.control is None:
            return 0.0
        return self.excitation.value_at(time_s)

    def cue_at(self, shown: Shown, speed_mps: float, applied_mps2: float, time_s: float) -> str | None:
        """The cue drawn with ``shown``: the band's (with hysteresis) or the legacy one.

        The followable cue judges the speed the car heads for: the speed that holding the
        applied control gives when the marker's time comes, ``preview_s`` from now (Eq. 1),
        against the band drawn for that time. It says "ease off" while the car, still below
        the band, is gaining on it fast enough to overshoot, and "accelerate" while it is
        falling through it: a flight director's lead on the drawn command, so that a
        participant who integrates the cue (the latched lever) or follows it with a high
        gain is not driven round the band (docs/design.md §11.5). The planned advice's cue
        judges the same speed: its marker too is the speed to reach by the marker's time.
        (Judging the speed itself, it drove 24 latched-lever participants who do what the
        cue says round the band at 22 mpg, with 31 collisions; docs/findings.md, issue 19's
        eighth part.) Above the band it says "brake" rather than "ease off" when
        coasting until the marker's time would still leave the car above the band
        (:func:`study.lab.cue.ease_off_or_brake`).
        """
        if self.mode == "legacy":
            return legacy_cue(applied_mps2, self.control)
        preview = shown.preview()
        judged = speed_mps
        if shown.preview_s is not None:
            judged = speed_after_holding_mps(speed_mps, applied_mps2, shown.preview_s, self.vehicle)
        cue = self.cue.update(judged, preview, time_s)
        if preview is None:
            return cue
        return ease_off_or_brake(cue, speed_after_holding_mps(speed_mps, 0.0, preview.preview_s, self.vehicle), preview)
