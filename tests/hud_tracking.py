"""A planned practice block at the HUD, driven by a pedal participant of chosen parameters (for the tests)."""

from dataclasses import replace
from pathlib import Path
from tempfile import TemporaryDirectory

import numpy as np

from drivermodel.personal import PersonalDriverModel
from drivermodel.profile import load_profile
from drivermodel.response import ResponseModel
from study.lab.block_setup import set_up_block
from study.lab.hud import Hud
from study.lab.live import BlockDrive, LiveSettings
from study.lab.participants.params import PedalParticipantParams
from study.lab.participants.pedal import PedalParticipant
from study.lab.planner import InlinePlanner
from study.lab.protocol import load_protocol
from study.recording.recorder import RunRecorder


def drive_planned_practice(delay_s: float, lag_s: float, seed: int, duration_s: float = 120.0,
                           noise_mps2: float = 0.1) -> ResponseModel:
    """The response model the learner holds after the default protocol's practice block, with the
    planned advice and its excitation, driven by a pedal participant with this delay and lag."""
    protocol = replace(load_protocol(None), advice="planned")
    block = replace(protocol.practice, duration_s=duration_s, seed=100 + seed)
    setup = set_up_block(block, protocol.population_profile, LiveSettings.unpaced(protocol).plan_settings)
    scenario = setup.scenario
    population = load_profile(protocol.population_profile)
    learner = PersonalDriverModel(population.bins, population.chain.transition, step_s=scenario.world.step_s)
    params = PedalParticipantParams(delay_s=delay_s, gain_per_s=0.5, lag_s=lag_s, noise_mps2=noise_mps2,
                                    correlation_s=1.0)
    participant = PedalParticipant(params, scenario.world.vehicle, np.random.default_rng(seed))
    with TemporaryDirectory() as folder:
        recorder = RunRecorder(Path(folder), "P1", 1, 1, {})
        drive = BlockDrive(block, setup, participant, Hud((640, 360)), recorder, learner,
                           LiveSettings.unpaced(protocol), protocol.lead_vehicle_gap_m, practice=True)
        drive.prepare(InlinePlanner())
        recorder.close(drive.run(lambda: False).status)
    return learner.response_model
