"""Bad input to ``simulate`` and ``tree``, by class: each exits 2 with one line naming the flag or key.

Every case must fail before an episode runs or a tree is built, and leave no file
behind. The classes are issue 11's item 13: sizes that never finish, values that make no
sense, output places that cannot be written, names that become paths, and smaller points.
"""

import json
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from assist.scenario_tree import ScenarioTree
from drivermodel.chain import MarkovChain
from drivermodel.profile import profile_path
from drivermodel.synthetic import PAPER_TRANSITION
from study.cli import main
from study.errors import InputError
from study.headless.figures import MAX_PANELS, plot_speeds
from study.scenario import load_scenario, scenario_labels

README = Path(__file__).resolve().parents[1] / "README.md"


def files_under(folder: Path) -> set[Path]:
    return {p.relative_to(folder) for p in folder.rglob("*")}


def assert_one_line_naming(capsys, *named: str) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err and "internal error" not in err, err
    for text in named:
        assert text in err, err
    return err


def refused(capsys, tmp_path: Path, argv: list[str], *named: str) -> str:
    """Run ``argv`` in-process: exit 2, one stderr line naming ``named``, and no new file under ``tmp_path``."""
    before = files_under(tmp_path)
    assert main(argv) == 2
    err = assert_one_line_naming(capsys, *named)
    assert files_under(tmp_path) == before, "a refused command left files behind"
    return err


# --- sizes that exhaust memory or never finish --------------------------------------------

SIZE_FLAGS = {
    "duration 1e12": (["--duration", "1e12"], "--duration"),
    "duration inf": (["--duration", "inf"], "--duration"),
    "duration nan": (["--duration", "nan"], "--duration"),
    "duration just above the limit": (["--duration", "7200.5"], "--duration"),
    "10000 vehicles": (["--vehicles", "10000"], "--vehicles"),
    "a billion vehicles": (["--vehicles", "1000000000"], "--vehicles"),
    "51 vehicles": (["--vehicles", "51"], "--vehicles"),
}


@pytest.mark.parametrize("case", sorted(SIZE_FLAGS))
def test_simulate_refuses_sizes_beyond_its_documented_limits(case, tmp_path, capsys):
    flags, named = SIZE_FLAGS[case]
    refused(capsys, tmp_path, ["simulate", *flags, "--out", str(tmp_path / "out")], named)


SIZE_KEYS = {
    "step of 1e-9 s": ("[world]\nstep_s = 1e-9\n", "world.step_s"),
    "duration of 1e12 s": ("[world]\nduration_s = 1e12\n", "world.duration_s"),
    "too many vehicle-steps": ("[world]\nstep_s = 0.01\nduration_s = 7200.0\n", "world.duration_s"),
    "mpc horizon of 100000": ("[controller.mpc]\nhorizon_steps = 100000\n", "controller.mpc.horizon_steps"),
    "tree of 10 million paths": ("[controller.mpc.tree]\nk = 10000000\n", "controller.mpc.tree.k"),
    "10 million draws": ("[controller.mpc.tree]\nn_max = 10000000\n", "controller.mpc.tree.n_max"),
    "capacity of 100000": ("[controller.mpc]\ncapacities = [1, 100000]\n", "controller.mpc.capacities"),
    "a light every micrometre": ("[world.road]\nlight_spacing_m = 1e-6\n", "world.road.light_spacing_m"),
    "a billion lights": ("[world.road]\nlight_count = 1000000000\n", "world.road.light_count"),
    "phases of a microsecond": ("[world.road.timing]\nred_s = [1e-6, 1e-6]\ngreen_s = [1e-6, 1e-6]\n",
                                "world.road.timing.red_s"),
    "too many light phases": ("[world]\nduration_s = 7200.0\nstep_s = 0.01\n"
                              "[world.fleet]\ninitial_positions_m = [0.0]\n[world.road]\nlight_spacing_m = 50.0\n"
                              "[world.road.timing]\nred_s = [0.01, 0.01]\ngreen_s = [0.01, 0.01]\n",
                              "world.road.timing.red_s"),
    "arrays nested 10000 deep": ("x = " + "[" * 10000 + "]" * 10000 + "\n", "nested too deeply"),
    "inline tables nested 3000 deep": ("x = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n", "nested too deeply"),
}


@pytest.mark.parametrize("case", sorted(SIZE_KEYS))
def test_a_scenario_file_beyond_the_limits_is_refused_naming_the_key(case, tmp_path, capsys):
    text, key = SIZE_KEYS[case]
    path = tmp_path / "big.toml"
    path.write_text(text)
    refused(capsys, tmp_path, ["simulate", "--scenario", str(path), "--out", str(tmp_path / "out")], str(path), key)


def test_the_vehicle_step_limit_names_the_flag_that_crossed_it(tmp_path, capsys):
    path = tmp_path / "long.toml"
    path.write_text("[world]\nduration_s = 7200.0\nstep_s = 0.25\n[world.fleet]\ninitial_positions_m = [0.0]\n")
    refused(capsys, tmp_path, ["simulate", "--scenario", str(path), "--vehicles", "40", "--out",
                               str(tmp_path / "out")], "--vehicles", "vehicle-steps")


TREE_SIZES = {
    "horizon 100000 most_probable": (["--horizon", "100000", "--method", "most_probable"], "--horizon"),
    "horizon 201": (["--horizon", "201"], "--horizon"),
    "k 10 million": (["--k", "10000000", "--method", "most_probable"], "--k"),
    "n-max 10 million": (["--n-max", "10000000"], "--n-max"),
    "full tree of 5^20 paths": (["--horizon", "20", "--method", "full"], "--horizon"),
}


@pytest.mark.parametrize("case", sorted(TREE_SIZES))
def test_tree_refuses_sizes_beyond_its_documented_limits(case, tmp_path, capsys):
    flags, named = TREE_SIZES[case]
    refused(capsys, tmp_path, ["tree", "--profile", "paper-scenario-1", "--root", "2", *flags], named)


def test_the_largest_most_probable_tree_allowed_is_built_in_seconds():
    # The best-first search this replaced did not finish the paper's Q at M = 50 in 300 s.
    code = ("from assist.scenario_tree import ScenarioTree; from drivermodel.profile import load_profile; "
            "t = ScenarioTree.most_probable(load_profile('paper-scenario-1').chain, 2, 200, 1000); print(t.size)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout.strip() == "1000", done.stderr


def test_most_probable_is_the_top_k_of_the_full_tree_on_the_paper_chain():
    chain = MarkovChain(np.array(PAPER_TRANSITION))
    everything = np.sort(ScenarioTree.full(chain, 1, 6).probabilities)[::-1]
    tree = ScenarioTree.most_probable(chain, 1, 6, 200)
    np.testing.assert_allclose(tree.probabilities, everything[:200], rtol=1e-9)  # in decreasing order
    assert len({tuple(p) for p in tree.bins}) == 200


def test_a_figure_of_many_vehicles_draws_a_few_panels_and_says_which(tmp_path):
    times = np.arange(0.0, 10.0, 0.5)
    trajectory = pd.DataFrame([{"time_s": t, "vehicle": v, "speed_mps": 10.0, "target_speed_mps": 10.0}
                               for v in range(1, 21) for t in times])
    path = plot_speeds(trajectory, tmp_path / "speeds.png", "twenty vehicles")
    width, height = struct.unpack(">II", path.read_bytes()[16:24])
    assert height <= round((2.4 * MAX_PANELS + 0.6) * 120)  # six panels, not twenty


# --- values that are accepted but make no sense ---------------------------------------------

NONSENSE_KEYS = {
    "initial speed above v_max": ("[world.fleet]\ninitial_speed_mps = 30.0\n", "world.fleet.initial_speed_mps"),
    "initial speed below v_min": ("[world.vehicle]\nv_min_mps = 5.0\n[world.fleet]\ninitial_speed_mps = 2.0\n",
                                  "world.fleet.initial_speed_mps"),
    "zeta width 0": ("[controller.mpc.smoothing]\nzeta_width_mps2 = 0.0\n", "controller.mpc.smoothing.zeta_width_mps2"),
    "standing width negative": ("[controller.mpc.smoothing]\nstanding_width_mps = -0.1\n",
                                "controller.mpc.smoothing.standing_width_mps"),
    "continuation width 0": ("[controller.mpc]\ncontinuation_mps2 = [0.0]\n", "controller.mpc.continuation_mps2"),
    "v_min above v_max": ("[world.vehicle]\nv_min_mps = 30.0\n", "world.vehicle.v_min_mps"),
    "negative length": ("[world.vehicle]\nlength_m = -4.5\n", "world.vehicle.length_m"),
    "vehicles overlapping at the start": ("[world.fleet]\ninitial_positions_m = [0.0, -2.0]\n",
                                          "world.fleet.initial_positions_m"),
    "route to a light that is not there": ("[world]\nroute_light = 9\n[world.road]\nlight_count = 3\n",
                                           "world.route_light"),
    "step that does not divide the duration": ("[world]\nduration_s = 10.3\n", "world.duration_s"),
    "NaN": ("[world.vehicle]\nmass_kg = nan\n", "world.vehicle.mass_kg"),
}


@pytest.mark.parametrize("case", sorted(NONSENSE_KEYS))
def test_a_scenario_value_that_makes_no_sense_is_refused_naming_the_key(case, tmp_path, capsys):
    text, key = NONSENSE_KEYS[case]
    path = tmp_path / "odd.toml"
    path.write_text(text)
    refused(capsys, tmp_path, ["simulate", "--scenario", str(path), "--out", str(tmp_path / "out")], str(path), key)


NONSENSE_FLAGS = {
    "simulate negative seed": (["simulate", "--seed", "-1", "--out", "{out}"], "--seed"),
    "simulate duration not a whole number of steps": (["simulate", "--duration", "10.3", "--out", "{out}"],
                                                       "--duration"),
    "tree negative seed": (["tree", "--profile", "paper-scenario-1", "--root", "2", "--seed", "-1"], "--seed"),
}


@pytest.mark.parametrize("case", sorted(NONSENSE_FLAGS))
def test_a_flag_value_that_makes_no_sense_is_refused_naming_the_flag(case, tmp_path, capsys):
    argv, named = NONSENSE_FLAGS[case]
    refused(capsys, tmp_path, [a.replace("{out}", str(tmp_path / "out")) for a in argv], named)


# --- output places that cannot be written -------------------------------------------------

def read_only_folder(tmp_path: Path) -> Path:
    """A folder this process cannot write to (root ignores permission bits, so then /sys)."""
    if os.geteuid() != 0:
        folder = tmp_path / "read-only"
        folder.mkdir()
        folder.chmod(0o555)
        return folder
    if Path("/sys").is_dir() and _unwritable(Path("/sys")):
        return Path("/sys")
    pytest.skip("no read-only folder for root on this machine")


def _unwritable(folder: Path) -> bool:
    try:
        (folder / ".driverloop-probe").touch()
    except OSError:
        return True
    (folder / ".driverloop-probe").unlink()
    return False


OUTPUT_PLACES = {
    "an empty path": (lambda tmp: "", "--out"),
    "an existing file": (lambda tmp: _file(tmp / "taken"), "--out"),
    "a folder under a file": (lambda tmp: str(Path(_file(tmp / "taken")) / "inside"), "--out"),
    "a read-only folder": (lambda tmp: str(read_only_folder(tmp)), "--out"),
    "a folder under a read-only folder": (lambda tmp: str(read_only_folder(tmp) / "new"), "--out"),
    "an earlier result without --overwrite": (lambda tmp: _earlier_result(tmp / "earlier"), "--overwrite"),
}


def _file(path: Path) -> str:
    path.write_text("not a folder\n")
    return str(path)


def _earlier_result(folder: Path) -> str:
    folder.mkdir()
    (folder / "summary.json").write_text("{}\n")
    return str(folder)


@pytest.mark.parametrize("case", sorted(OUTPUT_PLACES))
def test_simulate_refuses_an_output_place_it_cannot_write_before_running(case, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    place, named = OUTPUT_PLACES[case]
    out = place(tmp_path)
    ran = []
    monkeypatch.setattr("study.cli.simulate.run_scenario", lambda *a, **k: ran.append(a))
    refused(capsys, tmp_path, ["simulate", "--duration", "5", "--out", out], named)
    assert not ran, "the episode ran before the output place was checked"
    if case == "an earlier result without --overwrite":
        assert (tmp_path / "earlier" / "summary.json").read_text() == "{}\n"


def test_overwrite_replaces_an_earlier_result(tmp_path, capsys):
    out = tmp_path / "earlier"
    _earlier_result(out)
    assert main(["simulate", "--duration", "5", "--json", "--out", str(out), "--overwrite"]) == 0
    assert json.loads((out / "summary.json").read_text())["duration_s"] == 5.0
    assert not [p for p in out.iterdir() if p.name.startswith(".")], "a temporary file was left behind"


def test_an_interrupted_write_leaves_no_partial_result(tmp_path, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("study.cli.simulate.plot_speeds", interrupted)
    assert main(["simulate", "--duration", "5", "--out", str(tmp_path / "out")]) == 130
    assert list((tmp_path / "out").iterdir()) == []


# --- names that become paths ----------------------------------------------------------------

BAD_NAMES = ["../../x", "a/b", ".hidden", "-flag", "with space", "x" * 65, "", "caf\u00e9", "tab\there"]


@pytest.mark.parametrize("name", BAD_NAMES)
def test_a_scenario_name_that_is_not_a_safe_label_is_refused(name, tmp_path, capsys):
    path = tmp_path / "named.toml"
    path.write_text(f"name = {json.dumps(name)}\n")
    refused(capsys, tmp_path, ["simulate", "--scenario", str(path), "--out", str(tmp_path / "out")],
            str(path), "'name'")


def test_an_unnamed_file_whose_file_name_is_not_a_safe_label_is_refused(tmp_path, capsys):
    path = tmp_path / "my road.toml"
    path.write_text("[world]\nduration_s = 10.0\n")
    refused(capsys, tmp_path, ["simulate", "--scenario", str(path), "--out", str(tmp_path / "out")],
            str(path), "'name'")


def test_an_unnamed_scenario_file_is_named_after_its_file(tmp_path):
    path = tmp_path / "my-road.toml"
    path.write_text("[world]\nduration_s = 10.0\n")
    assert load_scenario(str(path)).name == "my-road"


def test_two_unnamed_files_of_the_same_file_name_get_distinct_labels(tmp_path):
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "road.toml").write_text("[world]\nduration_s = 10.0\n")
    first, second = str(tmp_path / "a" / "road.toml"), str(tmp_path / "b" / "road.toml")
    labels = scenario_labels([first, second, "paper-1", first])
    assert labels["paper-1"] == "paper-1"
    assert labels[first] != labels[second] and labels[first].startswith("road-") and labels[second].startswith("road-")
    assert scenario_labels([first]) == {first: "road"}


def test_two_files_that_declare_the_same_name_are_refused(tmp_path):
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "road.toml").write_text('name = "road"\n')
    with pytest.raises(InputError, match="'name'"):
        scenario_labels([str(tmp_path / "a" / "road.toml"), str(tmp_path / "b" / "road.toml")])


# --- smaller points -------------------------------------------------------------------------

def test_a_relative_driver_profile_is_read_beside_the_scenario_file(tmp_path, monkeypatch):
    folder = tmp_path / "study"
    folder.mkdir()
    shutil.copy(profile_path("heavy-footed"), folder / "mine.json")
    (folder / "road.toml").write_text('[driver]\nprofile = "mine.json"\n[controller]\nprofile = "heavy-footed"\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    scenario = load_scenario(str(folder / "road.toml"))
    assert Path(scenario.driver.profile).resolve() == (folder / "mine.json").resolve()
    assert scenario.controller.profile == "heavy-footed"  # a shipped name still means the shipped profile


def test_a_toml_file_with_a_byte_order_mark_says_so(tmp_path, capsys):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + b'name = "bom"\n')
    refused(capsys, tmp_path, ["simulate", "--scenario", str(path), "--out", str(tmp_path / "out")],
            str(path), "byte-order mark")


def test_a_configuration_file_that_is_a_device_or_a_pipe_is_refused_before_it_is_read(tmp_path, capsys):
    pipe = tmp_path / "protocol.toml"
    os.mkfifo(pipe)  # opened, it would wait for a writer for ever; /dev/zero would fill the memory
    for path in ("/dev/zero", str(pipe)):
        refused(capsys, tmp_path, ["session", "--participant", "P01", "--headless", "--synthetic", "perfect",
                                   "--protocol", path, "--out", str(tmp_path / "out")], path, "not a regular file")
