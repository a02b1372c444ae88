"""The fuel count in a session: counted before the personalised block, recorded, and obeyed."""

import json

import pandas as pd

from drivermodel.profile import load_profile, save_profile
from study.cli import main
from study.lab import live
from study.lab.fuel_count import FuelCount
from study.recording.bids import EVENTS, STEP_LOG, RunName
from study.scenario import shipped_scenario_path

PROTOCOL = ('counterbalance = "fixed"\nfuel_count_s = 20.0\n'
            '[practice]\nname = "practice"\ncondition = "passive"\nseed = 100\nduration_s = 60.0\n'
            '[[blocks]]\nname = "personalised"\ncondition = "personalised"\nseed = 1\nduration_s = 30.0\n')


def run(root, monkeypatch, lose: bool):
    if lose:  # a personal model that predicts less fuel saved than the population's
        monkeypatch.setattr(live, "count_fuel", lambda *args: FuelCount(20.0, (0, 1), (40.0, 40.0), (50.0, 50.0)))
    protocol = root / "p.toml"
    protocol.write_text(PROTOCOL)
    assert main(["session", "--participant", "P05", "--headless", "--synthetic", "pedal", "--protocol", str(protocol),
                 "--out", str(root)]) == 0
    folder = root / "sub-P05" / "ses-1" / "beh"
    sidecar = json.loads((folder / RunName("P05", 1, 2).file(STEP_LOG)).with_suffix(".json").read_text())
    return folder, sidecar


def test_the_personalised_block_records_its_fuel_count_as_event_and_sidecar_entry(tmp_path, monkeypatch):
    folder, sidecar = run(tmp_path, monkeypatch, lose=False)
    count = sidecar["fuel_count"]
    assert count["duration_s"] == 20.0 and len(count["personal_mpg"]) == len(count["population_mpg"]) == 2
    assert count["passed"] == (sum(count["personal_mpg"]) > 1.001 * sum(count["population_mpg"]))
    events = pd.read_csv(folder / RunName("P05", 1, 2).file(EVENTS), sep="\t")
    assert list(events["trial_type"]).count("fuel_count") == 1
    practice = json.loads((folder / RunName("P05", 1, 1).file(STEP_LOG)).with_suffix(".json").read_text())
    assert practice["fuel_count"] is None  # a passive block plans with no personal model
    # the practice identified the participant's tracking of the marker, which the count drives with
    assert practice["tracking_model"]["method"] == "closed-loop-pem" and practice["tracking_model"]["excitation"] is None
    assert sidecar["tracking_model"] == practice["tracking_model"]


def test_a_lost_fuel_count_keeps_the_population_model_planning_whatever_the_held_out_count(tmp_path, monkeypatch):
    folder, sidecar = run(tmp_path, monkeypatch, lose=True)
    assert sidecar["fuel_count"]["passed"] is False
    steps = pd.read_csv(folder / RunName("P05", 1, 2).file(STEP_LOG), sep="\t")
    assert set(steps["driver_model"].dropna()) == {"population"}
    assert sidecar["driver_model_at_end"] == "population"
    # the held-out count handed over (its switch is logged), yet no step planned with the person's model
    assert "personal" in [switch["model"] for switch in sidecar["personal_model_events"]]


def test_a_session_reads_no_scenario_or_profile_file_once_it_has_started(tmp_path, monkeypatch):
    scenario, profile = tmp_path / "road.toml", tmp_path / "population.json"
    scenario.write_text(shipped_scenario_path("paper-1").read_text())
    save_profile(load_profile("paper-scenario-1"), profile)
    protocol = tmp_path / "p.toml"
    protocol.write_text(f'population_profile = "{profile}"\n' + PROTOCOL.replace(
        'condition = "passive"\n', f'condition = "passive"\nscenario = "{scenario}"\n').replace(
        'condition = "personalised"\n', f'condition = "personalised"\nscenario = "{scenario}"\n'))
    started = live.BlockDrive.__init__

    def first_block_removes_the_files(self, *args, **kwargs):
        scenario.unlink(missing_ok=True)
        profile.unlink(missing_ok=True)
        started(self, *args, **kwargs)

    monkeypatch.setattr(live.BlockDrive, "__init__", first_block_removes_the_files)
    root = tmp_path / "root"
    assert main(["session", "--participant", "P05", "--headless", "--synthetic", "pedal", "--protocol", str(protocol),
                 "--out", str(root)]) == 0
    assert not scenario.exists() and not profile.exists()
    folder = root / "sub-P05" / "ses-1" / "beh"
    sidecar = json.loads((folder / RunName("P05", 1, 2).file(STEP_LOG)).with_suffix(".json").read_text())
    assert sidecar["status"] == "complete" and len(sidecar["fuel_count"]["personal_mpg"]) == 2
