"""Lab-session parts: input mapping, calibration, counterbalancing, the recorder and recover."""

import itertools
import json

import numpy as np
import pandas as pd
import pytest

from sim.params import VehicleParams
from study.cli import main
from study.lab.calibration import (AxisCalibration, DeviceCalibration, calibrate_from_samples, load_calibrations,
                                   save_calibration)
from study.lab.inputs import KeyboardInput, Pedals, applied_control, pedals_for
from study.lab.protocol import load_protocol
from study.recording.bids import run_folder, session_folder
from study.recording.columns import BEH_COLUMNS
from study.recording.protocol import Block, Protocol, participant_number, williams_order
from study.recording.recorder import RunRecorder, next_run_number
from study.recording.recover import recover

VEHICLE = VehicleParams()


def test_pedals_map_linearly_onto_the_applied_control_and_back():
    assert applied_control(Pedals(1.0, 0.0), VEHICLE) == 2.0
    assert applied_control(Pedals(0.0, 1.0), VEHICLE) == -3.0
    for u in (-3.0, -1.2, 0.0, 0.7, 2.0):
        assert applied_control(pedals_for(u, VEHICLE), VEHICLE) == pytest.approx(u)


def test_calibration_finds_each_pedals_axis_and_its_inversion():
    rng = np.random.default_rng(0)
    noise = lambda: rng.normal(0, 0.002, (30, 4))
    released = np.array([0.0, 1.0, -1.0, 0.2]) + noise()
    throttle = np.array([0.0, 1.0, 1.0, 0.2]) + noise()   # axis 2 goes from -1 up to +1
    brake = np.array([0.0, -1.0, -1.0, 0.2]) + noise()    # axis 1 is inverted: +1 released, -1 pressed
    cal = calibrate_from_samples(released, throttle, brake, deadzone=0.05)
    assert (cal.throttle.axis, cal.brake.axis) == (2, 1)
    assert cal.positions([0.0, 1.0, -1.0, 0.2]) == (0.0, 0.0)
    assert cal.positions([0.0, -1.0, 1.0, 0.2]) == pytest.approx((1.0, 1.0), abs=0.01)
    half_throttle, half_brake = cal.positions([0.0, 0.0, 0.0, 0.2])
    assert half_throttle == pytest.approx((0.5 - 0.05) / 0.95, abs=0.01) and half_brake == pytest.approx(half_throttle,
                                                                                                         abs=0.01)


def test_the_deadzone_reads_a_barely_touched_pedal_as_released():
    axis = AxisCalibration(0, released=0.0, pressed=1.0)
    assert axis.position(0.04, deadzone=0.05) == 0.0 and axis.position(0.5, 0.05) > 0.4


def test_calibrations_are_stored_per_device_guid(tmp_path):
    path = tmp_path / "calibration.json"
    a = DeviceCalibration(AxisCalibration(0, 0.0, 1.0), AxisCalibration(1, 1.0, -1.0))
    b = DeviceCalibration(AxisCalibration(2, -1.0, 1.0), AxisCalibration(3, -1.0, 1.0), deadzone=0.1)
    save_calibration(path, "guid-a", a)
    save_calibration(path, "guid-b", b)
    loaded = load_calibrations(path)
    assert loaded["guid-a"] == a and loaded["guid-b"] == b
    path.write_text(json.dumps({"guid-c": {"throttle": {"axis": 0, "released": 0.0, "pressed": 0.0},
                                           "brake": {"axis": 1, "released": 0.0, "pressed": 1.0}}}))
    with pytest.raises(ValueError, match="guid-c"):
        load_calibrations(path)


def test_the_keyboard_ramps_a_pedal_while_held_and_springs_it_back():
    keyboard = KeyboardInput(press_per_s=1.5, release_per_s=3.0)
    value = 0.0
    for _ in range(30):
        value = keyboard._ramp(value, True, 1 / 60)
    assert value == pytest.approx(0.75)
    for _ in range(10):
        value = keyboard._ramp(value, False, 1 / 60)
    assert value == pytest.approx(0.25)


@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_the_latin_square_balances_positions_and_carry_over(n):
    rows = [williams_order(n, r) for r in range(n if n % 2 == 0 else 2 * n)]
    for row in rows:
        assert sorted(row) == list(range(n))
    for position in range(n):
        counts = np.bincount([row[position] for row in rows], minlength=n)
        assert len(set(counts)) == 1  # every block equally often in every position
    pairs = [(a, b) for row in rows for a, b in zip(row, row[1:])]
    counts = {p: pairs.count(p) for p in itertools.permutations(range(n), 2)}
    assert len(set(counts.values())) == 1  # every block follows every other equally often


def test_the_block_order_follows_the_participant_number():
    protocol = load_protocol("default")
    group_7, order_7 = protocol.order_for(participant_number("P07"))
    group_1, order_1 = protocol.order_for(participant_number("P02"))
    assert group_7 == 7 % protocol.groups() and group_7 != group_1
    assert [b.name for b in order_7] != [b.name for b in order_1]
    assert sorted(b.name for b in order_7) == sorted(b.name for b in protocol.blocks)
    fixed = Protocol(blocks=(Block(name="a"), Block(name="b")), counterbalance="fixed")
    assert [b.name for b in fixed.order_for(5)[1]] == ["a", "b"]


def test_a_protocol_file_with_a_bad_condition_names_the_key(tmp_path, capsys):
    path = tmp_path / "p.toml"
    path.write_text('[[blocks]]\nname = "x"\ncondition = "magic"\n')
    assert main(["session", "--participant", "P1", "--headless", "--synthetic", "human", "--protocol", str(path),
                 "--out", str(tmp_path)]) == 2
    assert "blocks[0].condition" in capsys.readouterr().err


def test_the_recorder_never_overwrites_a_run_and_takes_the_next_number(tmp_path):
    folder = run_folder(tmp_path, "P1", 1)
    assert folder == tmp_path / "sub-P1" / "ses-1" / "beh"  # the BIDS datatype folder
    first = RunRecorder(folder, "P1", 1, 1, {"block": "a"})
    first.beh({"onset_s": 0.0, "block": "a"})
    first.close()
    with pytest.raises(FileExistsError):
        RunRecorder(folder, "P1", 1, 1, {"block": "again"})
    assert next_run_number(folder) == 2 and next_run_number(session_folder(tmp_path, "P1", 1)) == 2
    assert json.loads((folder / "sub-P1_ses-1_task-ecodrive_run-1_beh.json").read_text())["block"] == "a"


def test_a_new_run_of_a_session_recorded_in_the_older_layout_follows_its_runs(tmp_path):
    older = session_folder(tmp_path, "P1", 1)  # runs straight in ses-1/, as driverloop recorded them before beh/
    for run in (1, 2, 3):
        RunRecorder(older, "P1", 1, run, {"block": "a"}).close()
    assert next_run_number(older) == 4
    RunRecorder(run_folder(tmp_path, "P1", 1), "P1", 1, 4, {"block": "b"}).close()
    assert next_run_number(older) == 5


def test_a_recovered_run_with_no_step_logged_ends_with_an_aborted_event_at_a_numeric_onset(tmp_path):
    folder = run_folder(tmp_path, "P3", 1)
    rec = RunRecorder(folder, "P3", 1, 1, {"block": "b"})
    rec.frame({"onset_s": 0.25, "frame": 15})
    rec.sync()
    for handle, _ in rec._files.values():
        handle.close()
    recover(tmp_path)
    events = pd.read_csv(folder / "sub-P3_ses-1_task-ecodrive_run-1_events.tsv", sep="\t", keep_default_na=False)
    assert events.iloc[-1].to_dict() == {"onset": 0.25, "duration": 0, "trial_type": "aborted",
                                         "detail": "run recovered after a crash"}  # BIDS: onset is a number


def test_recover_closes_an_interrupted_run_so_that_fit_reads_it(tmp_path):
    folder = run_folder(tmp_path, "P2", 1)
    rec = RunRecorder(folder, "P2", 1, 1, {"block": "b"})
    rng = np.random.default_rng(1)
    for k in range(200):
        rec.beh({"onset_s": 0.5 * k, "error_mps2": float(rng.uniform(-0.3, 0.3))})
    rec.sync()
    for handle, _ in rec._files.values():  # the recorder dies: its files and the run's lock are let go
        handle.close()
    beh = folder / "sub-P2_ses-1_task-ecodrive_run-1_beh.tsv"
    with open(beh, "a") as handle:  # a crash in the middle of a row
        handle.write("100.0\tb\t20")
    assert [p.name for p in recover(folder).recovered] == ["sub-P2_ses-1_task-ecodrive_run-1_beh.json"]
    sidecar = json.loads((folder / "sub-P2_ses-1_task-ecodrive_run-1_beh.json").read_text())
    assert sidecar["status"] == "aborted" and sidecar["beh_rows"] == 200
    table = pd.read_csv(beh, sep="\t")
    assert list(table.columns) == list(BEH_COLUMNS) and len(table) == 200
    events = pd.read_csv(folder / "sub-P2_ses-1_task-ecodrive_run-1_events.tsv", sep="\t")
    assert events["trial_type"].iloc[-1] == "aborted"
    assert recover(folder).recovered == ()  # a closed run is left alone
    assert main(["fit", str(tmp_path / "sub-P2"), "--bins", "-0.3,-0.15,0,0.15,0.3", "-o",
                 str(tmp_path / "p.json")]) == 0
