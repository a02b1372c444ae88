"""A lab session's input checked at the edge, before anything is recorded: participant ids,
flags, the whole protocol, the planner's conditions and failures, and pedal calibration."""

from dataclasses import replace

import numpy as np
import pygame
import pytest

from drivermodel.synthetic import PAPER_TRANSITION
from sim.messages import Observation
from study.cli import calibrate, main
from study.lab.calibration import CalibrationError, calibrate_from_samples
from study.lab.planner import (InlinePlanner, PlannerError, PlannerProcess, PlannerSpec, build_controller,
                               set_up_planning)
from study.lab.protocol import load_protocol

NO_ADVICE = ('counterbalance = "fixed"\nlead_vehicle_gap_m = 0.0\n'
             '[practice]\nname = "practice"\ncondition = "none"\nduration_s = 1.0\n'
             '[[blocks]]\nname = "b"\ncondition = "none"\nduration_s = 1.0\n')


@pytest.fixture
def quick(tmp_path):
    """A protocol without advice (no planner) of two 1 s blocks, and a folder with nothing in it."""
    protocol = tmp_path / "quick.toml"
    protocol.write_text(NO_ADVICE)
    return protocol, tmp_path / "out"


def session(protocol, out, *extra: str, participant: str = "P01") -> list[str]:
    return ["session", "--participant", participant, "--headless", "--synthetic", "human", "--protocol",
            str(protocol), "--out", str(out), *extra]


def assert_refused(capsys, status: int, *words: str) -> str:
    err = capsys.readouterr().err
    assert status == 2 and err.startswith("driverloop: error: ") and err.count("\n") == 1, err
    for word in words:
        assert word in err, err
    return err


@pytest.mark.parametrize("participant", [
    "../../x", "P01/../../x", "P0\\1", "P0\n1", "P 01", "P01\t", "P٠٧", "P０７", "Pé01", "/tmp/P01",
    "P" + "1" * 299, "", "P-01", "P_01", "P.01"],
    ids=["parent", "nested-parent", "backslash", "newline", "space", "tab", "arabic-indic-digits",
         "fullwidth-digits", "non-ascii-letter", "absolute", "300-characters", "empty", "dash", "underscore", "dot"])
def test_participant_ids_that_are_not_bids_labels_exit_2_and_create_nothing(quick, capsys, participant):
    protocol, out = quick
    assert_refused(capsys, main(session(protocol, out, participant=participant)), "--participant")
    assert sorted(p.name for p in out.parent.rglob("*")) == ["quick.toml"]


def test_a_participant_id_of_64_ascii_letters_and_digits_is_a_label(quick, capsys):
    protocol, out = quick
    label = "P" + "7" * 63
    assert main(session(protocol, out, participant=label)) == 0
    assert (out / f"sub-{label}" / "ses-1" / "beh").is_dir()


@pytest.mark.parametrize("flags, flag", [
    (("--session", "0"), "--session"), (("--session", "-3"), "--session"), (("--session", "1000"), "--session"),
    (("--screenshot-every", "0"), "--screenshot-every"), (("--screenshot-every", "-1"), "--screenshot-every"),
    (("--screenshot-every", "inf"), "--screenshot-every"), (("--screenshot-every", "nan"), "--screenshot-every"),
    (("--duration", "0"), "--duration"), (("--duration", "3601"), "--duration"), (("--duration", "1e12"), "--duration"),
    (("--duration", "inf"), "--duration"), (("--duration", "nan"), "--duration"),
    (("--window", "0x0"), "--window"), (("--window=-640x360",), "--window"), (("--window", "100000x100000"), "--window"),
    (("--window", "1280x720x3"), "--window"), (("--window", "١٢٨٠x720"), "--window"), (("--window", "wide"), "--window"),
    (("--speed-noise", "nan"), "--speed-noise"), (("--speed-noise", "inf"), "--speed-noise"),
    (("--speed-noise", "-0.1"), "--speed-noise"), (("--device", "-1"), "--device")],
    ids=lambda v: " ".join(v) if isinstance(v, tuple) else "")
def test_flags_outside_their_documented_bounds_exit_2_and_create_nothing(quick, capsys, flags, flag):
    protocol, out = quick
    assert_refused(capsys, main(session(protocol, out, *flags)), flag)
    assert not out.exists()


def test_an_out_folder_that_is_a_file_is_refused(quick, capsys):
    protocol, out = quick
    out.write_text("not a folder")
    assert_refused(capsys, main(session(protocol, out)), "--out")


TOP = 'counterbalance = "fixed"\nlead_vehicle_gap_m = 0.0\n'
PRACTICE = '[practice]\nname = "practice"\ncondition = "passive"\nduration_s = 1.0\n'
BLOCK = '[[blocks]]\nname = "b"\ncondition = "passive"\nduration_s = 1.0\n'
SECOND = BLOCK.replace('"b"', '"x"')
BAD_PROTOCOLS = {
    "planner-setting-value": (TOP + 'planner_settings = ["controller.mpc.tree.k=-1"]\n' + PRACTICE + BLOCK,
                              "planner_settings"),
    "planner-setting-key": (TOP + 'planner_settings = ["controller.mpc.no_such_key=1"]\n' + PRACTICE + BLOCK,
                            "planner_settings"),
    "planner-setting-form": (TOP + 'planner_settings = ["controller.mpc.tree.k"]\n' + PRACTICE + BLOCK,
                             "planner_settings"),
    "population-profile": (TOP + 'population_profile = "no-such-profile"\n' + PRACTICE + BLOCK, "population_profile"),
    "practice-scenario": (TOP + PRACTICE + 'scenario = "no-such-scenario"\n' + BLOCK, "practice.scenario"),
    "block-scenario": (TOP + PRACTICE + BLOCK + SECOND + 'scenario = "no-such-scenario"\n', "blocks[1].scenario"),
    "block-seed": (TOP + PRACTICE + BLOCK + SECOND + "seed = -1\n", "blocks[1].seed"),
    "block-duration": (TOP + PRACTICE + BLOCK + SECOND.replace("1.0", "1e12"), "blocks[1].duration_s"),
    "block-distance": (TOP + PRACTICE + BLOCK + SECOND + "distance_m = inf\n", "blocks[1].distance_m"),
}


@pytest.mark.parametrize("case", sorted(BAD_PROTOCOLS))
def test_the_whole_protocol_is_checked_before_anything_is_recorded(tmp_path, capsys, case):
    """Every fault names the protocol file and its key, before the practice block is recorded."""
    text, key = BAD_PROTOCOLS[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "out"
    assert_refused(capsys, main(session(path, out)), str(path), key)
    assert not out.exists()


def test_the_paper_smpc_condition_plans_with_the_papers_chain_whatever_the_population_profile():
    settings = load_protocol("default").planner_settings
    paper = build_controller(set_up_planning(PlannerSpec("paper-1", "paper-smpc", "over-correcting", 1, settings)))
    np.testing.assert_array_equal(paper.error_model.chain.transition, np.array(PAPER_TRANSITION))
    personal = build_controller(set_up_planning(PlannerSpec("paper-1", "personalised", "over-correcting", 1, settings)))
    over_correcting_first_row = [0.02, 0.05, 0.18, 0.4, 0.35]  # data/profiles/over-correcting.json
    np.testing.assert_allclose(personal.error_model.chain.transition[0], over_correcting_first_row)


def broken_planning():
    """A planner set up with a driver model that is none: building its controller fails inside the planner."""
    return replace(set_up_planning(PlannerSpec("paper-1", "passive", "paper-scenario-1", 1)), model=(None, None))


def test_an_error_inside_the_planner_process_is_raised_in_the_session_as_a_planner_error():
    planner = PlannerProcess()
    try:
        observation = Observation(vehicle=1, step=0, time_s=0.0, step_s=0.5, position_m=0.0, speed_mps=10.0,
                                  spat=None, predecessor=None, last_error_mps2=None)
        with pytest.raises(PlannerError, match="the planner failed: .*Error"):
            planner.configure(broken_planning(), observation, 60.0)
        assert planner._process.is_alive()  # it reported the failure and waits for the next block
    finally:
        planner.close()
    assert not planner._process.is_alive()


def test_the_inline_planner_reports_a_failure_as_the_planner_process_does():
    observation = Observation(vehicle=1, step=0, time_s=0.0, step_s=0.5, position_m=0.0, speed_mps=10.0,
                              spat=None, predecessor=None, last_error_mps2=None)
    messages = []
    for planner in (PlannerProcess(), InlinePlanner()):
        try:
            with pytest.raises(PlannerError) as raised:
                planner.configure(broken_planning(), observation, 60.0)
            messages.append(str(raised.value))
        finally:
            planner.close()
    assert messages[0] == messages[1] and messages[0].startswith("the planner failed: ")


STILL = np.zeros((30, 3))
PRESSED = {axis: np.where(np.arange(3) == axis, 1.0, 0.0) * np.ones((30, 3)) for axis in range(3)}


@pytest.mark.parametrize("throttle, brake, pedal", [(STILL, PRESSED[1], "throttle"), (PRESSED[0], STILL, "brake"),
                                                    (PRESSED[0], PRESSED[0], "brake")],
                         ids=["throttle-still", "brake-still", "brake-on-the-throttle-axis"])
def test_a_pedal_that_did_not_move_during_calibration_is_a_calibration_error(throttle, brake, pedal):
    with pytest.raises(CalibrationError, match=f"the {pedal} did not move"):
        calibrate_from_samples(STILL, throttle, brake)


class StillJoystick:
    def get_name(self):
        return "test pedals"

    def get_guid(self):
        return "guid-still"


def test_calibrate_with_a_pedal_that_did_not_move_exits_2_and_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(pygame.joystick, "get_count", lambda: 1)
    monkeypatch.setattr(pygame.joystick, "Joystick", lambda index: StillJoystick())
    monkeypatch.setattr(calibrate, "sample_pose", lambda hud, joystick, words: STILL.tolist())
    target = tmp_path / "calibration.json"
    assert_refused(capsys, main(["calibrate", "--calibration", str(target)]), "did not move")
    assert not target.exists()


@pytest.mark.parametrize("flag", ["--out", "--screenshot"])
def test_an_empty_output_path_is_a_one_line_usage_error_and_writes_nothing_in_the_working_folder(
        quick, capsys, monkeypatch, flag):
    protocol, out = quick
    monkeypatch.chdir(out.parent)
    argv = session(protocol, out, "--screenshot", "shots")
    argv[argv.index(flag) + 1] = ""
    with pytest.raises(SystemExit) as ended:
        main(argv)
    err = capsys.readouterr().err
    assert ended.value.code == 2 and err.count("\n") == 1 and f"argument {flag}: expected a path" in err, err
    assert sorted(p.name for p in out.parent.rglob("*")) == ["quick.toml"]


@pytest.mark.parametrize("place", ["taken.txt", "taken.txt/sub", "/proc/driverloop-test/shots"],
                         ids=["a-file", "a-file-in-the-way", "under-proc"])
def test_a_screenshot_folder_that_cannot_be_made_is_refused_before_the_out_folder_is_created(quick, capsys, place):
    protocol, out = quick
    (out.parent / "taken.txt").write_text("a file in the way\n")
    shots = place if place.startswith("/") else str(out.parent / place)
    assert_refused(capsys, main(session(protocol, out, "--screenshot", shots)), "--screenshot", place)
    assert sorted(p.name for p in out.parent.rglob("*")) == ["quick.toml", "taken.txt"]


@pytest.mark.parametrize("calibration, flag", [(None, "--device"), ("folder", "--calibration")],
                         ids=["no-joystick", "calibration-is-a-folder"])
def test_a_missing_joystick_or_unreadable_calibration_is_refused_before_the_out_folder_is_created(
        quick, capsys, monkeypatch, calibration, flag):
    protocol, out = quick
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setattr(pygame.joystick, "get_count", lambda: 0)
    extra = ("--calibration", str(out.parent / calibration)) if calibration else ("--calibration", str(out.parent / "c.json"))
    if calibration:
        (out.parent / calibration).mkdir()
    argv = ["session", "--participant", "P01", "--input", "joystick", "--protocol", str(protocol), "--out", str(out),
            *extra]
    assert_refused(capsys, main(argv), flag)
    assert not out.exists()


@pytest.mark.parametrize("name", ["../../evil", "a/b", "..", ".hidden", "a\\b", "a\nb", "", "x" * 65],
                         ids=["parent", "slash", "dot-dot", "leading-dot", "backslash", "newline", "empty", "65-chars"])
@pytest.mark.parametrize("which, key", [("practice", "practice.name"), ("block", "blocks[0].name")])
def test_block_names_that_would_become_unsafe_file_names_exit_2_naming_the_protocol_and_key(
        tmp_path, capsys, name, which, key):
    """Block names become screenshot file names, so they follow the scenario name rule."""
    quoted = name.replace("\\", "\\\\").replace("\n", "\\n")
    text = NO_ADVICE.replace('name = "practice"' if which == "practice" else 'name = "b"', f'name = "{quoted}"')
    path = tmp_path / "p.toml"
    path.write_text(text)
    out, shots = tmp_path / "work" / "out", tmp_path / "work" / "shots"
    assert_refused(capsys, main(session(path, out, "--screenshot", str(shots))), str(path), key)
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["p.toml"]
