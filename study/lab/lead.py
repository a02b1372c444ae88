"""The simulated car ahead of a lab block: a connected car that follows GLOSA exactly, or
a car driven without SPaT.

It starts ``gap_m`` ahead (bumper to bumper) at the participant's speed, takes its
controller's control at each control step, holds it over the step's frames, and tells the
car behind its position and speed over V2V, with no plan. ``driving = "glosa"`` follows
GLOSA's advice on the lights' SPaT; ``"none"`` drives as the ``none`` controller's driver
(Treiber's IDM with the lamps it sees, ``drivermodel.free_driving``), so that the car
ahead hands no SPaT through the gap. A block (``study.lab.live.BlockDrive``) and the
gate's fuel count (``study.lab.fuel_count``) drive the same car.
"""

from assist.glosa import GlosaController
from drivermodel.free_driving import FreeDriver
from sim.backend import SCALAR
from sim.lights import Road
from sim.messages import Observation, V2VMessage
from sim.vehicle import step as vehicle_step


class LeadCar:
    """The car ahead: its state, the control it holds, and the GLOSA controller that sets it.

    Parameters
    ----------
    scenario : Scenario
        The block's scenario: its vehicle, GLOSA and target-speed settings.
    behind_m, speed_mps : float
        The participant's start: position (m) and speed.
    gap_m : float
        How far ahead (bumper to bumper) the car starts.
    driving : str
        ``glosa`` or ``none`` (module docstring).
    """

    def __init__(self, scenario, behind_m: float, speed_mps: float, gap_m: float, driving: str = "glosa"):
        self.vehicle = scenario.world.vehicle
        self.position_m, self.speed_mps = behind_m + gap_m + self.vehicle.length_m, speed_mps
        self.control_mps2 = 0.0
        self.controller = FreeDriver(self.vehicle, scenario.controller.free_driving) if driving == "none" else \
            GlosaController(self.vehicle, scenario.controller.glosa, scenario.controller.target)

    def advise(self, road: Road, step: int, time_s: float, step_s: float) -> None:
        """Take the controller's control for the control step that begins at ``time_s``."""
        light = road.next_light(self.position_m)
        obs = Observation(vehicle=0, step=step, time_s=time_s, step_s=step_s, position_m=self.position_m,
                          speed_mps=self.speed_mps, spat=light.spat(time_s) if light else None, predecessor=None,
                          last_error_mps2=None)
        self.control_mps2 = self.controller.advise(obs).control_mps2

    def move(self, dt_s: float) -> None:
        """Drive ``dt_s`` on the control held."""
        self.position_m, self.speed_mps = vehicle_step(self.position_m, self.speed_mps, self.control_mps2, dt_s,
                                                       self.vehicle, SCALAR)

    def message(self, time_s: float) -> V2VMessage:
        """What it tells the car behind."""
        return V2VMessage(0, time_s, self.position_m, self.speed_mps)

    def gap_m(self, behind_m: float) -> float:
        """The bumper-to-bumper gap to a car at ``behind_m``."""
        return self.position_m - behind_m - self.vehicle.length_m
