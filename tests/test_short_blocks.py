"""Blocks shorter than the planner's horizon: the shortest a path accepts is one control
step, planned over the whole horizon as the road goes on; one shorter is refused (issue 31)."""

import json
from pathlib import Path

import numpy as np
import pytest

from drivermodel.tracking import TrackingRecord, identify_tracking
from study.cli import main
from study.lab.protocol import load_protocol
from study.recording.bids import find_runs
from tests.test_bad_input import refused

ONE_STEP_S = "0.5"
"""The lab scenarios' control step: the shortest block."""


def sidecars(root: Path) -> list[dict]:
    return [json.loads(r.sidecar.read_text()) for r in find_runs(root)]


@pytest.mark.parametrize("extra", [("--synthetic", "keyboard", "--advice", "planned"),
                                   ("--synthetic", "keyboard", "--keyboard-reading", "literal"),
                                   ("--synthetic", "pedal", "--advice", "legacy")],
                         ids=["planned", "literal-reader", "legacy"])
def test_a_session_of_one_step_blocks_records_every_block_complete(tmp_path, extra):
    root = tmp_path / "root"
    assert main(["session", "--participant", "P01", "--headless", *extra, "--duration", ONE_STEP_S,
                 "--out", str(root)]) == 0
    recorded = sidecars(root)
    assert len(recorded) == 1 + len(load_protocol(None).blocks)
    assert {s["status"] for s in recorded} == {"complete"} and {s["beh_rows"] for s in recorded} == {1}


def test_a_cohort_of_one_step_blocks_with_planned_advice_records_its_participant(tmp_path):
    root = tmp_path / "root"
    assert main(["cohort", "--synthetic", "keyboard", "--advice", "planned", "--participants", "1",
                 "--duration", ONE_STEP_S, "--workers", "1", "--out", str(root)]) == 0
    assert {s["status"] for s in sidecars(root)} == {"complete"}


@pytest.mark.parametrize("command", [["session", "--participant", "P01", "--headless", "--synthetic", "keyboard"],
                                     ["cohort", "--synthetic", "keyboard", "--participants", "1", "--workers", "1"]])
@pytest.mark.parametrize("duration", ["0.49", "1e-9"])
def test_a_block_shorter_than_one_step_is_refused_naming_the_shortest(tmp_path, capsys, command, duration):
    refused(capsys, tmp_path, [*command, "--duration", duration, "--out", str(tmp_path / "root")],
            "--duration", "at least 0.5 s")


def test_a_protocol_whose_practice_is_one_step_runs_and_one_shorter_is_refused(tmp_path, capsys):
    source = (Path(__file__).parents[1] / "data" / "protocols" / "default.toml").read_text()
    one_step = tmp_path / "one-step.toml"
    one_step.write_text(source.replace("duration_s = 120.0", "duration_s = 0.5", 1))
    assert main(["session", "--participant", "P01", "--headless", "--synthetic", "perfect", "--protocol",
                 str(one_step), "--duration", "0.5", "--out", str(tmp_path / "a")]) == 0
    shorter = tmp_path / "shorter.toml"
    shorter.write_text(source.replace("duration_s = 120.0", "duration_s = 0.25", 1))
    refused(capsys, tmp_path, ["session", "--participant", "P01", "--headless", "--synthetic", "perfect",
                               "--protocol", str(shorter), "--out", str(tmp_path / "b")],
            "shorter.toml", "practice.duration_s", "at least 0.5 s")


def test_a_tracking_record_shorter_than_the_longest_delay_identifies_nothing():
    """Fewer samples than the delays tried (10 of 0.1 s): no model, rather than a broadcast error."""
    n = 5
    record = TrackingRecord(0.1, list(np.linspace(0, 1, n)), list(np.linspace(0, 0.9, n)), [0.1] * n, [True] * n)
    assert identify_tracking(record, 0.5, 2.0) is None
