"""The pedal participant: a speed tracker at the pedals, perceiving only the HUD
(:class:`PedalParticipant`)."""

import math
from dataclasses import asdict

import numpy as np

from sim.params import KMH_PER_MPS, VehicleParams
from sim.vehicle import resistance_mps2
from study.lab.cue import SLOWING
from study.lab.display import Display
from study.lab.inputs import FrameInput, Pedals, pedals_for
from study.lab.participants.params import PedalParticipantParams, check_error_scale, scale_described
from study.lab.participants.perception import DelayedDisplay, LightRule, approach_band_kmh, target_band_kmh

HOLD_MPS2 = 1.0
"""The brake a pedal participant holds (as a control, m/s^2) standing at a red ..."""
STANDSTILL_KMH = 5.0
"""... and from this speed on, braking for it."""


class PedalParticipant:
    """A speed tracker at the pedals, perceiving only the HUD.

    Each frame, from the display of ``delay_s`` ago: the wanted net acceleration
    ``gain_per_s * (aim - speed)``, twice as firm for the part of the error outside the
    drawn band (they correct lazily inside the band, firmly outside it), within ``[-comfort_decel, comfort_accel]`` and
    bounded by the cue. Stopping for a light, the aim is their approach speed
    (:func:`approach_band_kmh`) until the stop takes ``comfort_decel_mps2``; from then on
    they brake, at least with the deceleration that stops the car in time, and below
    :data:`STANDSTILL_KMH` hold the brake at :data:`HOLD_MPS2`. To it they add
    the car's resistance at the speed read (Eq. 1), the pedal that holds a speed. The
    foot reaches that control through a first-order lag ``lag_s`` and adds
    Ornstein-Uhlenbeck noise of standard deviation ``error_scale * noise_mps2``; the sum,
    clipped to the car's bounds, goes on the pedals as :func:`study.lab.inputs.pedals_for`
    puts it.

    Parameters
    ----------
    params : PedalParticipantParams
    vehicle : VehicleParams
    rng : numpy.random.Generator
        The noise's stream.
    error_scale : float
        The noise's scale against ``noise_mps2`` (1: as drawn; a planted effect
        otherwise, docs/design.md §12.5). On the same stream the noise path is the
        unscaled one times this.
    """

    name = "synthetic"

    def __init__(self, params: PedalParticipantParams, vehicle: VehicleParams, rng: np.random.Generator,
                 error_scale: float = 1.0):
        self.params, self.vehicle, self.rng = params, vehicle, rng
        self.error_scale = check_error_scale(error_scale)
        self.sigma_mps2 = self.error_scale * params.noise_mps2  # the foot's noise
        self.eyes = DelayedDisplay(params.delay_s)
        self.light = LightRule(params.comfort_decel_mps2, params.stop_margin_m, -vehicle.u_min_mps2, params.delay_s,
                               params.delay_s + params.lag_s, params.anticipation_decel_mps2)
        self.cruise_kmh = params.cruise_fraction * vehicle.v_max_mps * KMH_PER_MPS
        self.wanted_mps2 = 0.0  # the applied control they aim for
        self.pedal_mps2 = 0.0  # where the lagged foot is
        self.noise_mps2 = float(rng.normal(0.0, self.sigma_mps2))
        self.braking = False  # braking to stop for a light

    def read(self, frame: FrameInput) -> Pedals:
        seen = self.eyes.perceive(frame.time_s, frame.display)
        if seen is not None:
            self.wanted_mps2 = 0.0 if seen.paused else self._wanted(seen)
        p, dt = self.params, frame.frame_s
        self.pedal_mps2 += (1.0 - math.exp(-dt / p.lag_s)) * (self.wanted_mps2 - self.pedal_mps2)
        decay = math.exp(-dt / p.correlation_s)
        kick = self.sigma_mps2 * math.sqrt(1.0 - decay * decay)
        self.noise_mps2 = decay * self.noise_mps2 + kick * float(self.rng.normal())
        control = float(np.clip(self.pedal_mps2 + self.noise_mps2, self.vehicle.u_min_mps2, self.vehicle.u_max_mps2))
        return pedals_for(control, self.vehicle)

    def _wanted(self, d: Display) -> float:
        """The applied control they aim for on seeing ``d``."""
        p = self.params
        aim, _, _ = target_band_kmh(d, self.cruise_kmh, 0.0)
        stopping = self.light.update(d, aim)
        aim, low, high = approach_band_kmh(d, self.cruise_kmh, 0.0, self.light, stopping)
        v = d.speed_kmh
        error_kmh = aim - v + max(low - v, 0.0) - max(v - high, 0.0)  # twice as firm outside the band
        net = min(max(p.gain_per_s * error_kmh / KMH_PER_MPS, -p.comfort_decel_mps2), p.comfort_accel_mps2)
        if d.cue in SLOWING:
            net = min(net, 0.0)
        elif d.cue == "accelerate" and not stopping:
            net = max(net, 0.0)
        resisting = resistance_mps2(v / KMH_PER_MPS, self.vehicle)
        if not stopping:
            self.braking = False
            return net + resisting
        needed = self.light.required_decel_mps2(d)
        self.braking = self.braking or needed >= p.comfort_decel_mps2
        if v <= STANDSTILL_KMH and (self.braking or v == 0):
            return -HOLD_MPS2
        if self.braking:  # on the brake, not the throttle, until they stand
            return min(net + resisting, resisting - needed, 0.0)
        return net + resisting

    def handle_event(self, event) -> str | None:
        return None

    def describe(self) -> dict:
        return {"device": "synthetic", "driver": "pedal", "params": asdict(self.params),
                **scale_described(self.error_scale)}
