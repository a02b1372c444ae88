"""A lab session with a block without advice, blocks that end at a place, and fuel under every model.

The control condition of a study is driving without advice (condition ``none``). Its
blocks, like the advised ones, end where every condition ends (``end_at_m``), so that
their mpg compare the same road; the car ahead drives without SPaT, or there is none.
"""

import json
from pathlib import Path

import pandas as pd
import pytest

from drivermodel.free_driving import FreeDriver
from sim.lights import Phase, SpatMessage
from sim.messages import Observation
from study.cli import main
from study.lab.display import Display
from study.lab.lead import LeadCar
from study.lab.participants.perception import LightRule
from study.scenario import load_scenario, with_overrides
from tests.test_bad_input import refused

DEFAULT = Path(__file__).resolve().parents[1] / "data" / "protocols" / "default.toml"
BLOCKS = """
[practice]
name = "practice"
condition = "passive"
scenario = "paper-1"
seed = 100
duration_s = 30.0

[[blocks]]
name = "advised"
condition = "passive"
scenario = "paper-1"
seed = 1
duration_s = 200.0
end_at_m = 600.0

[[blocks]]
name = "own"
condition = "none"
scenario = "paper-1"
seed = 1
duration_s = 200.0
end_at_m = 600.0
"""


def protocol_file(tmp_path: Path, head: str = 'lead_vehicle_gap_m = 0.0', blocks: str = BLOCKS) -> Path:
    path = tmp_path / "own.toml"
    path.write_text(f'name = "own"\ncounterbalance = "fixed"\nadvice = "followable"\n{head}\n{blocks}')
    return path


def sidecars(root: Path) -> dict[str, dict]:
    found = {}
    for path in sorted(root.rglob("*_run-*_beh.json")):
        sidecar = json.loads(path.read_text())
        found[sidecar["block"]] = sidecar
    return found


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("own")
    out = tmp / "lab"
    assert main(["session", "--participant", "P01", "--headless", "--synthetic", "pedal",
                 "--protocol", str(protocol_file(tmp)), "--out", str(out)]) == 0
    return out


def test_a_block_with_a_place_to_end_ends_there_in_every_condition(recorded):
    for block in ("advised", "own"):
        sidecar = sidecars(recorded)[block]
        assert sidecar["status"] == "complete" and sidecar["end_at_m"] == 600.0
        assert 600.0 <= sidecar["distance_m"] < 600.0 + 20.0 * 0.5  # within one control step of the place
        assert sidecar["travel_time_s"] < 200.0


def test_every_block_records_its_mpg_under_every_fuel_model(recorded):
    for sidecar in sidecars(recorded).values():
        assert sidecar["mpg_eq2"] == pytest.approx(sidecar["mpg"])
        assert sidecar["fuel_classes"]["hbefa4"] == "HBEFA4/PC_petrol_Euro-4"
        for model in ("hbefa4", "phemlight5"):
            assert 0 < sidecar[f"mpg_{model}"] < sidecar["mpg"]  # both charge idling and cruising more


def test_the_block_without_advice_shows_none_and_is_driven_at_the_participants_own_speed(recorded):
    steps = pd.read_csv(next(recorded.rglob("*run-3_beh.tsv")), sep="\t", na_values="n/a")
    assert (steps["condition"] == "none").all() and steps["advised_control_mps2"].isna().all()
    assert steps["speed_mps"].max() > 14.0  # a cruise of 54-68 km/h, not a crawl


def test_analyze_reports_every_contrast_under_every_fuel_model_with_the_distance_and_time(recorded, tmp_path):
    out = tmp_path / "analysis"
    assert main(["analyze", str(recorded), "--out", str(out), "--contrast", "passive-none"]) == 0
    contrasts = pd.read_csv(out / "contrasts.tsv", sep="\t", na_values="n/a")
    rows = contrasts[contrasts["contrast"] == "passive-none"]
    assert set(rows["fuel_model"]) == {"eq2", "hbefa4", "phemlight5"}
    assert rows["travel_time_diff_s"].notna().all() and rows["distance_diff_m"].notna().all()
    runs = pd.read_csv(out / "runs.tsv", sep="\t", na_values="n/a")
    assert {"travel_time_s", "mpg_hbefa4", "mpg_phemlight5"} <= set(runs.columns)
    assert "## Under each fuel model" in (out / "report.md").read_text()


def test_a_contrast_of_unequal_driving_says_so_in_its_note():
    from study.analysis.results import like_with_like
    pairs = pd.DataFrame({"distance_a_m": [2400.0, 2500.0], "distance_b_m": [2250.0, 2260.0],
                          "travel_time_a_s": [300.0, 300.0], "travel_time_b_s": [300.0, 300.0]})
    distance, time, note = like_with_like(pairs, "passive", "none")
    assert distance == pytest.approx(195.0) and time == 0.0
    assert "passive drove 195 m" in note and "more than none" in note


def test_a_car_ahead_without_spat_stops_for_a_red_it_sees():
    scenario = with_overrides(load_scenario("paper-1"), vehicles=1)
    lead = LeadCar(scenario, 0.0, 15.0, 40.0, driving="none")
    assert isinstance(lead.controller, FreeDriver)
    line = lead.position_m + 150.0

    class RedRoad:
        def next_light(self, position_m):
            class Light:
                def spat(self, time_s):
                    return SpatMessage(1, line, Phase.RED, 100.0, (15.0, 40.0))
            return Light() if position_m < line else None

    for k in range(120):
        lead.advise(RedRoad(), k, 0.5 * k, 0.5)
        for _ in range(30):
            lead.move(0.5 / 30)
    assert lead.speed_mps < 0.1 and line - 3.0 < lead.position_m < line


def test_without_advice_a_participant_drives_on_at_their_own_speed_towards_a_light_they_will_stop_for():
    rule = LightRule(2.0, 3.0, 3.0, 0.5, 1.0)
    far_red = Display(speed_kmh=9, light_phase="green", light_countdown_s=5, light_distance_m=490)
    assert rule.update(far_red, 60.0) and rule.approach_kmh == 60.0
    advised = LightRule(2.0, 3.0, 3.0, 0.5, 1.0)
    assert advised.update(Display(speed_kmh=9, advised_kmh=40, light_phase="green", light_countdown_s=5,
                                  light_distance_m=490), 40.0)
    assert advised.approach_kmh == 9.0  # with advice they hold their speed: the marker slows for the light


@pytest.mark.parametrize("head, named", [
    ('lead_vehicle_driving = "idm"', "lead_vehicle_driving"),
    ('lead_vehicle_gap_m = 40.0', None),
])
def test_a_protocol_key_out_of_its_form_exits_2_naming_it(tmp_path, capsys, head, named):
    if named is None:
        blocks = BLOCKS.replace("end_at_m = 600.0", "end_at_m = -5.0", 1)
        named = "end_at_m"
    else:
        blocks = BLOCKS
    path = protocol_file(tmp_path, head, blocks)
    refused(capsys, tmp_path, ["session", "--participant", "P01", "--headless", "--synthetic", "pedal",
                               "--protocol", str(path), "--out", str(tmp_path / "lab")], named)


def test_observation_of_a_lead_without_spat_needs_only_the_lamp():
    driver = FreeDriver(with_overrides(load_scenario("paper-1"), vehicles=1).world.vehicle)
    green = SpatMessage(1, 200.0, Phase.GREEN, 30.0, (40.0, 15.0))
    advice = driver.advise(Observation(0, 0, 0.0, 0.5, 0.0, 15.0, green, None, None))
    assert advice.plan is None and advice.control_mps2 > 0.0


def test_without_advice_an_anticipating_participant_approaches_a_red_no_faster_than_they_can_slow_in_time():
    from study.lab.participants.perception import approach_band_kmh
    red = Display(speed_kmh=60, light_phase="red", light_countdown_s=30, light_distance_m=103)
    gentle, late = LightRule(2.0, 3.0, 3.0, 0.5, 1.0, 0.5), LightRule(2.0, 3.0, 3.0, 0.5, 1.0, None)
    for rule in (gentle, late):
        assert rule.update(red, 60.0)
    assert approach_band_kmh(red, 60.0, 0.0, gentle, True)[0] == pytest.approx(10.0 * 3.6)  # sqrt(2 * 0.5 * 100)
    assert approach_band_kmh(red, 60.0, 0.0, late, True)[0] == 60.0
    advised = Display(speed_kmh=60, advised_kmh=60, light_phase="red", light_countdown_s=30, light_distance_m=103)
    assert approach_band_kmh(advised, 60.0, 0.0, gentle, True)[0] == 60.0  # advised, the marker does the slowing


def test_a_block_sumo_cannot_score_keeps_its_recording_with_eq2_alone(tmp_path, monkeypatch):
    import sim.fuel_models as fuel_models

    def broken(*args, **kwargs):
        raise RuntimeError("SUMO's emissionsDrivingCycle failed: a test")
    monkeypatch.setattr(fuel_models, "fuel_rates_mgps", broken)
    out = tmp_path / "lab"
    assert main(["session", "--participant", "P01", "--headless", "--synthetic", "pedal", "--duration", "5",
                 "--protocol", str(protocol_file(tmp_path)), "--out", str(out)]) == 0
    for sidecar in sidecars(out).values():
        assert sidecar["status"] == "complete" and sidecar["mpg_eq2"] == pytest.approx(sidecar["mpg"])
        assert sidecar["mpg_hbefa4"] == "not available" == sidecar["mpg_phemlight5"]
    events = pd.concat(pd.read_csv(p, sep="\t") for p in out.rglob("*_events.tsv"))
    assert (events["trial_type"] == "fuel_models").sum() == 3
