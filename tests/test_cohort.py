"""``driverloop cohort``: synthetic participants through a protocol into one root, resumable (docs/design.md §13.2).

Blocks are :data:`DURATION_S` long so that each participant's session takes about a second.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from study.cli import main
from study.lab.cohort import participant_ids
from study.lab.protocol import load_protocol
from study.recording.bids import find_runs
from study.recording.cohort_root import RECORD, STAGING
from study.recording.protocol import participant_number
from tests.recordings import assert_same_recordings, recordings

DURATION_S = "3"
ENV = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy", "MPLBACKEND": "Agg"}


def cohort(root: Path, *extra: str, participants: int = 2, kind: str = "pedal") -> int:
    return main(["cohort", "--synthetic", kind, "--participants", str(participants), "--duration", DURATION_S,
                 "--workers", "1", *extra, "--out", str(root)])


def test_participants_are_numbered_from_the_first_as_session_names_them():
    assert participant_ids(3) == ["P01", "P02", "P03"]
    assert participant_ids(2, first=99) == ["P99", "P100"]


def test_a_cohort_records_each_participant_whole_in_their_counterbalanced_order_and_records_itself(tmp_path, capsys):
    root = tmp_path / "root"
    assert cohort(root, "--first-participant", "4", participants=2) == 0
    protocol = load_protocol("default")
    for participant in ("P04", "P05"):
        group, order = protocol.order_for(participant_number(participant))
        sidecars = sorted((json.loads(r.sidecar.read_text()) for r in find_runs(root / f"sub-{participant}")),
                          key=lambda s: s["run"])
        assert [s["block"] for s in sidecars] == [protocol.practice.name, *(b.name for b in order)]
        assert {s["status"] for s in sidecars} == {"complete"} and {s["group"] for s in sidecars} == {group}
        assert (root / f"sub-{participant}/ses-1/beh/sub-{participant}_ses-1_profile.json").is_file()
    table = pd.read_csv(root / "participants.tsv", sep="\t")
    assert table["participant_id"].tolist() == ["sub-P04", "sub-P05"]
    record = json.loads((root / RECORD).read_text())
    assert record["configuration"]["synthetic"] == "pedal" and record["configuration"]["duration_s"] == 3.0
    assert set(record["participants"]) == {"P04", "P05"}
    assert set(record["participants"].values()) == {record["configuration_hash"]}
    assert "run now" in capsys.readouterr().out and not (root / STAGING).exists()


def test_a_rerun_keeps_whole_participants_runs_the_missing_ones_and_refuses_another_configuration(tmp_path, capsys):
    root = tmp_path / "root"
    assert cohort(root, participants=1) == 0
    first = {p: p.stat().st_mtime_ns for p in (root / "sub-P01").rglob("*")}
    assert cohort(root, participants=2) == 0
    assert "1 run now, 1 kept" in capsys.readouterr().out
    assert {p: p.stat().st_mtime_ns for p in (root / "sub-P01").rglob("*")} == first
    runs = len(load_protocol(None).blocks) + 1
    assert len(find_runs(root)) == 2 * runs
    assert cohort(root, "--error-scale", "paper-smpc=2", participants=2) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "driverloop: error: --out " + str(root) + ": sub-P01 was recorded with error_scale.paper-smpc=(absent), "
        "this cohort has error_scale.paper-smpc=2.0; pass --overwrite to rerun this cohort's participants, "
        "or choose another folder"]
    assert cohort(root, "--error-scale", "paper-smpc=2", "--overwrite", participants=2) == 0
    assert "2 run now, 0 kept" in capsys.readouterr().out
    assert len(find_runs(root)) == 2 * runs and pd.read_csv(root / "participants.tsv", sep="\t").shape[0] == 2


def test_a_root_with_another_protocols_runs_or_a_session_of_its_own_is_refused(tmp_path, capsys):
    root = tmp_path / "root"
    protocol = Path(__file__).resolve().parents[1] / "bench" / "personalisation.toml"
    assert main(["session", "--participant", "P01", "--headless", "--synthetic", "perfect", "--duration", "2",
                 "--protocol", str(protocol), "--out", str(root)]) == 0
    before = sorted(root.rglob("*"))
    assert cohort(root) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and "holds runs of another protocol" in error[0] and "personalisation-check" in error[0]
    assert sorted(root.rglob("*")) == before, "the refused root is left as it was"
    other = tmp_path / "other"
    assert main(["session", "--participant", "P02", "--headless", "--synthetic", "perfect", "--duration", "2",
                 "--out", str(other)]) == 0
    assert cohort(other) == 2
    assert "sub-P02 was not recorded by driverloop cohort (pass --overwrite" in capsys.readouterr().err


def test_a_cohort_killed_midway_resumes_without_losing_or_duplicating_a_participant(tmp_path):
    root, whole = tmp_path / "killed", tmp_path / "whole"
    argv = [sys.executable, "-m", "study.cli", "cohort", "--synthetic", "pedal", "--participants", "3",
            "--duration", DURATION_S, "--workers", "1", "--out", str(root)]
    process = subprocess.Popen(argv, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not (root / "sub-P01").exists() and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert (root / "sub-P01").exists() and not (root / "sub-P03").exists(), "killed after the first participant"
    assert subprocess.run(argv, env=ENV, capture_output=True).returncode == 0
    assert cohort(whole, participants=3) == 0
    assert_same_recordings(recordings(root), recordings(whole))
    assert pd.read_csv(root / "participants.tsv", sep="\t")["participant_id"].tolist() == ["sub-P01", "sub-P02",
                                                                                           "sub-P03"]
    assert not (root / STAGING).exists()


def test_sigterm_ends_the_cohort_and_its_workers_with_one_line_and_no_staged_files(tmp_path):
    root = tmp_path / "root"
    argv = [sys.executable, "-m", "study.cli", "cohort", "--synthetic", "pedal", "--participants", "4",
            "--duration", DURATION_S, "--workers", "2", "--out", str(root)]
    process = subprocess.Popen(argv, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    deadline = time.monotonic() + 120
    while not (root / RECORD).exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # the workers are driving
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 143 and len(err.strip().splitlines()) == 1, err
    for _ in range(100):  # the workers have ended too: the process group is empty
        try:
            os.killpg(process.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        pytest.fail("a worker outlived the cohort")
    assert not (root / STAGING).exists()
    whole = [p.name for p in root.glob("sub-*")]
    assert all(len(find_runs(root / name)) == len(load_protocol(None).blocks) + 1 for name in whole)


def test_a_dask_cluster_whose_workers_have_their_own_folders_records_what_local_processes_record(tmp_path):
    distributed = pytest.importorskip("distributed")
    local, on_dask = tmp_path / "local", tmp_path / "dask"
    assert main(["cohort", "--synthetic", "keyboard", "--participants", "2", "--duration", DURATION_S,
                 "--workers", "2", "--out", str(local)]) == 0
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  local_directory=str(tmp_path / "worker")) as cluster:
        assert main(["cohort", "--synthetic", "keyboard", "--participants", "2", "--duration", DURATION_S,
                     "--scheduler", cluster.scheduler_address, "--out", str(on_dask)]) == 0
    assert_same_recordings(recordings(local), recordings(on_dask))


@pytest.mark.parametrize("argv, message", [
    (["--synthetic", "robot", "--participants", "2"], "--synthetic 'robot': expected keyboard, pedal, perfect"),
    (["--synthetic", "markov:no-such", "--participants", "2"], "--synthetic markov:no-such: "),
    (["--synthetic", "pedal", "--participants", "0"], "--participants: expected an integer from 1 to 999, got 0"),
    (["--synthetic", "pedal", "--participants", "10000000000000000000000"], "--participants: expected an integer"),
    (["--synthetic", "pedal", "--participants", "5", "--first-participant", "996"],
     "--first-participant: expected an integer from 1 to 995"),
    (["--synthetic", "pedal", "--participants", "2", "--first-participant", "0"], "--first-participant"),
    (["--synthetic", "pedal", "--participants", "2", "--workers", "0"], "--workers: expected an integer from 1"),
    (["--synthetic", "perfect", "--participants", "2", "--error-scale", "passive=2"],
     "--error-scale: only with --synthetic keyboard or pedal"),
    (["--synthetic", "pedal", "--participants", "2", "--duration", "nan"], "--duration: expected a number"),
    (["--synthetic", "pedal", "--participants", "2", "--keyboard-mode", "pogo"], "--keyboard-mode 'pogo'"),
    (["--synthetic", "keyboard", "--participants", "2", "--keyboard-reading", "skim"], "--keyboard-reading 'skim'"),
    (["--synthetic", "pedal", "--participants", "2", "--keyboard-reading", "literal"],
     "--keyboard-reading literal: only for --synthetic keyboard"),
    (["--synthetic", "keyboard", "--participants", "2", "--keyboard-reading", "literal", "--error-scale",
      "passive=2"], "--error-scale: not with --keyboard-reading literal"),
    (["--synthetic", "pedal", "--participants", "2", "--scheduler", "nowhere"], "--scheduler: expected"),
])
def test_bad_cohort_input_exits_2_with_one_line_and_creates_nothing(tmp_path, capsys, argv, message):
    root = tmp_path / "root"
    assert main(["cohort", *argv, "--out", str(root)]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and message in error[0], error
    assert not root.exists()
