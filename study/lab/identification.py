"""The participant's tracking, logged as the HUD draws it and identified in closed loop at a block's end
(docs/design.md §11.8).

A block whose planned advice carries the known excitation (:mod:`drivermodel.excitation`)
logs, every :data:`drivermodel.tracking.SAMPLE_S`, the marker drawn, the speed, the net
acceleration the participant commands and whether they can be expected to track it;
:meth:`TrackingLog.identify` fits :func:`drivermodel.tracking.identify_tracking` to it.
"""

import numpy as np

from drivermodel.excitation import Multisine
from drivermodel.response import ResponseModel
from drivermodel.tracking import SAMPLE_S, TrackingRecord, identify_tracking
from sim.params import VehicleParams
from sim.vehicle import resistance_mps2

MOVING_MPS = 2.0
"""Below this speed a participant creeps or stands rather than tracks."""
RED_MARGIN_S = 2.0
"""A red ending this soon after the car would reach it still makes a participant slow for it."""
DECIDING_WITHIN_M = 150.0
"""A light this near whose phase changes before the car reaches it at its speed is one a
participant decides on by its countdown, stopping or going as they judge, whatever the
marker says (:class:`study.lab.participants.perception.LightRule`, and people)."""


def deciding_at_light(phase: str, countdown_s: float, distance_m: float, speed_mps: float) -> bool:
    """Whether the participant is deciding on the light ahead rather than tracking the marker: at
    their speed they would reach it while it is red (within :data:`RED_MARGIN_S` of its end), or
    it turns red before they reach it and is near."""
    arrival_s = distance_m / max(speed_mps, 0.5)
    if phase == "red":
        return arrival_s < countdown_s + RED_MARGIN_S
    return phase == "green" and arrival_s > countdown_s and distance_m <= DECIDING_WITHIN_M


class TrackingLog:
    """Samples of one block's tracking, every ``SAMPLE_S`` of frames.

    Parameters
    ----------
    excitation : Multisine or None
        The signal in the block's marker (None: none, as in the followable advice's practice).
    frame_s : float
    vehicle : VehicleParams
    """

    def __init__(self, excitation: Multisine | None, frame_s: float, vehicle: VehicleParams):
        self.excitation, self.vehicle = excitation, vehicle
        self.every = max(int(round(SAMPLE_S / frame_s)), 1)
        self.step_s = self.every * frame_s
        self.rows: list[tuple[float, float, float, float, float]] = []

    def frame(self, frame: int, marker_mps: float | None, speed_mps: float, applied_mps2: float, spat,
              position_m: float) -> None:
        """One frame: kept every ``every``-th, while a marker is drawn. ``spat`` is the next light's
        (``None`` without one): a sample where the participant decides on it
        (:func:`deciding_at_light`) is kept but not fitted."""
        if frame % self.every or marker_mps is None:
            return
        deciding = spat is not None and deciding_at_light(str(spat.phase), spat.time_to_change_s,
                                                          spat.stop_line_m - position_m, speed_mps)
        net = applied_mps2 - resistance_mps2(speed_mps, self.vehicle)
        self.rows.append((marker_mps, speed_mps, net, speed_mps >= MOVING_MPS and not deciding))

    def identify(self, control_step_s: float, preview_s: float) -> ResponseModel | None:
        """The tracking identified from the block (None with too few samples)."""
        if not self.rows:
            return None
        columns = np.array(self.rows).T
        record = TrackingRecord(self.step_s, *columns[:3], tracking=columns[3].astype(bool))
        return identify_tracking(record, control_step_s, preview_s,
                                 excitation=None if self.excitation is None else self.excitation.describe())
