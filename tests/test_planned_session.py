"""A headless session with the planned advice (docs/design.md §11.7, §11.8): the plan's markers drawn,
the practice marker excited and the participant's tracking identified from it."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from drivermodel.excitation import MAX_PEAK_MPS
from study.recording.bids import STEP_LOG, RunName

PROTOCOL = ('counterbalance = "fixed"\nadvice = "planned"\nexcitation_mps = 0.75\n'
            '[practice]\nname = "practice"\ncondition = "passive"\nseed = 100\nduration_s = 120.0\n'
            '[[blocks]]\nname = "personalised"\ncondition = "personalised"\nseed = 1\nduration_s = 20.0\n')


@pytest.fixture(scope="module")
def session(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("planned")
    protocol = root / "planned.toml"
    protocol.write_text(PROTOCOL)
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
    done = subprocess.run([str(Path(sys.executable).with_name("driverloop")), "session", "--participant", "P04",
                           "--headless", "--synthetic", "pedal", "--protocol", str(protocol), "--out", str(root)],
                          env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return root / "sub-P04" / "ses-1" / "beh"


def steps(folder: Path, run: int) -> pd.DataFrame:
    return pd.read_csv(folder / RunName("P04", 1, run).file(STEP_LOG), sep="\t")


def test_the_practice_marker_carries_the_known_excitation_and_the_blocks_after_it_do_not(session):
    practice, block = steps(session, 1), steps(session, 2)
    assert 0 < practice["excitation_mps"].abs().max() <= MAX_PEAK_MPS
    assert abs(practice["excitation_mps"].mean()) < 0.2
    assert (block["excitation_mps"] == 0).all()


def test_the_planned_marker_lies_within_its_band_and_the_sidecars_say_planned(session):
    for run in (1, 2):
        rows = steps(session, run).dropna(subset=["advised_speed_mps"])
        assert np.all(rows["advised_band_low_mps"] <= rows["advised_speed_mps"] + 1e-9)
        assert np.all(rows["advised_speed_mps"] <= rows["advised_band_high_mps"] + 1e-9)
    sidecars = [json.loads(p.read_text()) for p in sorted(session.glob("*_beh.json"))]
    assert [(s["advice"], s["preview_s"]) for s in sidecars] == [("planned", 2.0), ("planned", 2.0)]


def test_the_participants_tracking_is_identified_in_closed_loop_from_the_excited_practice(session):
    practice = json.loads(sorted(session.glob("*_beh.json"))[0].read_text())
    model = practice["response_model"]
    assert model["method"] == "closed-loop-pem" and model["excitation"]["peak_mps"] == 0.75
    drawn = practice["input"]["params"]
    assert abs(model["delay_s"] - drawn["delay_s"]) <= 0.5
    planned = practice["planned_response"]  # its delay and lag, at gain 1 (docs/design.md §11.8)
    assert (planned["delay_s"], planned["lag_s"], planned["gain"]) == (model["delay_s"], model["lag_s"], 1.0)
