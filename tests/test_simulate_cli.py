"""``driverloop simulate``: its files, its JSON, and its handling of bad scenario files."""

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from study.cli import main
from tests.checks import assert_trajectory_obeys_the_paper

TRAJECTORY_CONTRACT = ["time_s", "vehicle", "position_m", "speed_mps", "advised_control_mps2",
                       "applied_control_mps2", "error_mps2", "fuel_ml", "target_speed_mps", "next_light",
                       "light_phase"]
SUMMARY_CONTRACT = ["scenario", "controller", "driver", "seed", "duration_s", "software_version", "config",
                    "vehicles"]
VEHICLE_CONTRACT = ["id", "distance_m", "fuel_ml", "mpg", "travel_time_s", "idle_s", "stops", "red_violations",
                    "min_gap_m", "collisions", "rms_tracking_error_mps2"]


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim")
    assert main(["simulate", "--scenario", "paper-1", "--seed", "3", "--duration", "100", "--out", str(out)]) == 0
    return out


def test_simulate_writes_the_trajectory_with_the_contract_columns(simulated):
    trajectory = pd.read_parquet(simulated / "trajectory.parquet")
    assert set(TRAJECTORY_CONTRACT) <= set(trajectory.columns)
    assert len(trajectory) == 3 * 200 and sorted(trajectory["vehicle"].unique()) == [1, 2, 3]
    assert set(trajectory["light_phase"]) <= {"red", "green"}
    assert_trajectory_obeys_the_paper(trajectory)


def test_simulate_summary_has_the_contract_fields_and_matches_the_trajectory(simulated):
    summary = json.loads((simulated / "summary.json").read_text())
    assert set(SUMMARY_CONTRACT) <= set(summary)
    assert (summary["scenario"], summary["controller"], summary["driver"], summary["seed"]) == \
        ("paper-1", "glosa", "markov", 3)
    trajectory = pd.read_parquet(simulated / "trajectory.parquet")
    for vehicle in summary["vehicles"]:
        assert set(VEHICLE_CONTRACT) <= set(vehicle)
        rows = trajectory[trajectory["vehicle"] == vehicle["id"]]
        assert vehicle["fuel_ml"] == pytest.approx(rows["fuel_ml"].sum())
        last = rows.iloc[-1]
        assert vehicle["distance_m"] == pytest.approx(last["position_m"] + 0.5 * last["speed_mps"]
                                                      - rows.iloc[0]["position_m"])
        assert vehicle["mpg"] == pytest.approx((vehicle["distance_m"] / 1609.344) / (vehicle["fuel_ml"] / 3785.41))
    assert summary["config"]["world"]["vehicle"]["mass_kg"] == 1200.0


def test_simulate_draws_the_space_time_and_speed_figures(simulated):
    for name in ("space_time.png", "speeds.png"):
        assert (simulated / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_json_flag_prints_only_the_summary_on_stdout(tmp_path, capsys):
    assert main(["simulate", "--scenario", "paper-2", "--driver", "perfect", "--duration", "20", "--json",
                 "--out", str(tmp_path)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["driver"] == "perfect" and summary["scenario"] == "paper-2"
    assert all(v["rms_tracking_error_mps2"] == 0.0 for v in summary["vehicles"])


def test_vehicles_flag_extends_the_fleet_at_its_spacing(tmp_path, capsys):
    assert main(["simulate", "--vehicles", "5", "--duration", "10", "--json", "--out", str(tmp_path)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["config"]["world"]["fleet"]["initial_positions_m"] == [0.0, -25.0, -50.0, -75.0, -100.0]


BAD_FILES = {
    "unknown key": ("[world]\nduraton_s = 10\n", "world.duraton_s"),
    "wrong type": ("[world]\nduration_s = \"long\"\n", "world.duration_s"),
    "number as string": ("[world.vehicle]\nmass_kg = \"1200\"\n", "world.vehicle.mass_kg"),
    "out of range": ("[world.vehicle]\nmass_kg = -5.0\n", "world.vehicle.mass_kg"),
    "bad interval": ("[world.road.timing]\nred_s = [43.0, 37.0]\n", "world.road.timing.red_s"),
    "short interval": ("[world.road.timing]\nred_s = [43.0]\n", "world.road.timing.red_s"),
    "rows not summing to 1": ("[driver]\ntransition = [[0.5, 0.6], [0.5, 0.5]]\nbins_mps2 = [-0.1, 0.1]\n",
                              "driver.transition"),
    "ragged matrix": ("[driver]\nbins_mps2 = [-0.1, 0.1]\ntransition = [[0.5, 0.5], [1.0]]\n", "driver.transition"),
    "NaN in Q": ("[driver]\nbins_mps2 = [-0.1, 0.1]\ntransition = [[nan, 0.5], [0.5, 0.5]]\n", "driver.transition"),
    "bins not increasing": ("[driver]\nbins_mps2 = [0.1, -0.1]\ntransition = [[0.5, 0.5], [0.5, 0.5]]\n",
                            "driver.bins_mps2"),
    "shape mismatch": ("[driver]\nbins_mps2 = [-0.1, 0.0, 0.1]\ntransition = [[0.5, 0.5], [0.5, 0.5]]\n",
                       "driver.transition"),
    "unknown controller": ("[controller]\nname = \"magic\"\n", "controller.name"),
    "unordered fleet": ("[world.fleet]\ninitial_positions_m = [0.0, 10.0]\n", "world.fleet.initial_positions_m"),
    "not a table": ("world = 3\n", "world"),
    "not TOML": ("[world\n", "not valid TOML"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_a_bad_scenario_file_exits_2_with_one_line_naming_the_key(case, tmp_path, capsys):
    text, named = BAD_FILES[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["simulate", "--scenario", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err and named in err
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_a_missing_scenario_file_exits_2(tmp_path, capsys):
    assert main(["simulate", "--scenario", str(tmp_path / "nope.toml"), "--out", str(tmp_path)]) == 2
    assert "no such file" in capsys.readouterr().err


def test_a_bad_flag_value_exits_2_naming_the_flag(tmp_path, capsys):
    assert main(["simulate", "--vehicles", "0", "--out", str(tmp_path)]) == 2
    assert "--vehicles" in capsys.readouterr().err


def test_the_installed_console_script_runs_and_finds_its_shipped_data(tmp_path):
    exe = Path(sys.executable).with_name("driverloop")
    done = subprocess.run([str(exe), "simulate", "--duration", "5", "--json", "--out", str(tmp_path)],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["scenario"] == "paper-1"
    bad = subprocess.run([str(exe), "simulate", "--scenario", "nope.toml", "--out", str(tmp_path)],
                         capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


def test_the_ideal_controller_refuses_an_erring_driver(tmp_path, capsys):
    assert main(["simulate", "--controller", "ideal", "--driver", "markov", "--out", str(tmp_path)]) == 2
    assert "--driver markov" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["paper-1", "paper-2"])
def test_the_shipped_scenario_files_list_the_defaults_but_for_their_bins(name):
    from dataclasses import replace

    from study.scenario import Scenario, load_scenario

    scenario = load_scenario(name)
    default = Scenario()
    assert scenario.world == default.world and scenario.controller == default.controller
    assert replace(scenario.driver, bins_mps2=default.driver.bins_mps2) == default.driver
