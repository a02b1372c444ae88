"""`driverloop recover` leaves a run that is still being recorded alone, and closes it once its recorder is dead."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from study.cli import main
from study.recording.bids import EVENTS, SIDECAR, STEP_LOG, RunName, run_folder, session_folder
from study.recording.dataset import record_participant
from study.recording.files import probe_run
from study.recording.recorder import RunRecorder
from study.recording.recover import recover


def test_recover_skips_a_run_whose_recorder_in_this_process_is_still_open(tmp_path):
    folder = run_folder(tmp_path, "P3", 1)
    recorder = RunRecorder(folder, "P3", 1, 1, {"block": "b"})
    recorder.beh({"onset_s": 0.0, "error_mps2": 0.1})
    result = recover(folder)
    assert result.recovered == () and [run.recorder_pid for run in result.live] == [os.getpid()]
    recorder.close()
    sidecar = json.loads((folder / "sub-P3_ses-1_task-ecodrive_run-1_beh.json").read_text())
    assert sidecar["status"] == "complete" and sidecar["beh_rows"] == 1
    assert recover(folder).live == ()


def test_recover_skips_a_live_headless_session_and_recovers_it_after_a_sigkill(tmp_path, capsys):
    cmd = [str(Path(sys.executable).with_name("driverloop")), "session", "--participant", "P1", "--headless",
           "--synthetic", "human", "--realtime", "--duration", "30", "--out", str(tmp_path)]
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
    process = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    folder = tmp_path / "sub-P1" / "ses-1" / "beh"
    sidecar = folder / "sub-P1_ses-1_task-ecodrive_run-1_beh.json"
    beh, events = (folder / RunName("P1", 1, 1).file(suffix) for suffix in (STEP_LOG, EVENTS))
    try:
        deadline = time.monotonic() + 60
        while not (sidecar.exists() and beh.exists() and beh.read_text().count("\n") >= 3):
            assert process.poll() is None and time.monotonic() < deadline, "the session never started recording"
            time.sleep(0.05)
        assert json.loads(sidecar.read_text())["status"] == "running"
        size_before = beh.stat().st_size

        assert main(["recover", str(tmp_path)]) == 0
        out = capsys.readouterr().out
        assert f"skipped live run {sidecar} (still being recorded by pid {process.pid})" in out
        assert "recovered" not in out
        document = json.loads(sidecar.read_text())
        assert document["status"] == "running" and "recovered" not in document
        assert beh.stat().st_size >= size_before  # never truncated
        assert "aborted" not in events.read_text()
        assert process.poll() is None  # the session went on recording
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=30)

    assert main(["recover", str(tmp_path)]) == 0
    assert f"recovered {sidecar} (aborted)" in capsys.readouterr().out
    assert json.loads(sidecar.read_text())["status"] == "aborted"
    assert events.read_text().splitlines()[-1].split("\t")[2] == "aborted"


def test_recover_names_a_file_that_is_not_a_run_and_an_unreadable_sidecar_and_changes_nothing(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("not a run")
    assert main(["recover", str(tmp_path / "notes.txt")]) == 2
    assert "notes.txt: not a run's file" in capsys.readouterr().err
    folder = run_folder(tmp_path, "P4", 1)
    recorder = RunRecorder(folder, "P4", 1, 1, {"block": "b"})
    recorder.beh({"onset_s": 0.0, "error_mps2": 0.1})
    del recorder  # its process died: the run is interrupted, its lock free
    broken = folder / "sub-P4_ses-1_task-ecodrive_run-2_beh.json"
    broken.write_text("{")
    assert main(["recover", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(broken) in err and "internal error" not in err
    assert json.loads((folder / "sub-P4_ses-1_task-ecodrive_run-1_beh.json").read_text())["status"] == "running"


def interrupted_run(root: Path, run: int = 1, older_layout: bool = False) -> Path:
    """A run whose recorder died (its lock is free) with a partial last line; returns its sidecar.
    ``older_layout``: in ``ses-1/`` itself, as driverloop recorded runs before the ``beh/`` folder."""
    folder = (session_folder if older_layout else run_folder)(root, "P5", 1)
    recorder = RunRecorder(folder, "P5", 1, run, {"block": "b"})
    recorder.beh({"onset_s": 0.0, "error_mps2": 0.1})
    recorder.sync()
    del recorder
    with open(folder / RunName("P5", 1, run).file(STEP_LOG), "a", encoding="utf-8") as handle:
        handle.write("0.5\tb")  # the crash cut this line
    return folder / RunName("P5", 1, run).file(SIDECAR)


def test_recover_closes_the_interrupted_runs_of_a_session_folder_in_the_older_layout_and_in_beh(tmp_path, capsys):
    older, newer = interrupted_run(tmp_path, 1, older_layout=True), interrupted_run(tmp_path, 2)
    assert older.parent == tmp_path / "sub-P5" / "ses-1" and newer.parent == older.parent / "beh"
    assert main(["recover", str(older.parent)]) == 0
    out = capsys.readouterr().out
    for sidecar in (older, newer):
        assert f"recovered {sidecar} (aborted)" in out
        document = json.loads(sidecar.read_text())
        assert document["status"] == "aborted" and document["beh_rows"] == 1  # the line the crash cut dropped
        assert not Path(str(sidecar).replace("_beh.json", "_beh.tsv")).read_text().endswith("0.5\tb")
        assert Path(str(sidecar).replace("_beh.json", "_events.tsv")).read_text().splitlines()[-1].split("\t")[2] \
            == "aborted"


def test_recover_takes_a_roots_data_dictionaries_for_what_they_are_not_runs(tmp_path, capsys):
    record_participant(tmp_path, "P5", 1, "0.1.0")  # the root's task-ecodrive_beh.json, named like a sidecar
    sidecar = interrupted_run(tmp_path)
    assert recover(tmp_path).recovered == (sidecar,)
    dictionary = tmp_path / "task-ecodrive_beh.json"
    assert main(["recover", str(dictionary)]) == 2
    assert f"{dictionary}: not a run's file" in capsys.readouterr().err


def snapshot(root: Path) -> dict:
    return {p: (p.read_bytes() if p.is_file() else None) for p in sorted(root.rglob("*"))}


@pytest.mark.parametrize("breakage", ["sidecar nested 100000 deep", "beh.tsv a folder", "frames.tsv a folder"])
def test_recover_refuses_a_broken_run_with_one_line_naming_its_file_and_changes_no_run(tmp_path, capsys, breakage):
    interrupted_run(tmp_path / "a")  # a good interrupted run, found before the broken one
    folder = tmp_path / "b" / "sub-P6" / "ses-1"
    prefix = folder / "sub-P6_ses-1_task-ecodrive_run-1"
    folder.mkdir(parents=True)
    named = {"sidecar nested 100000 deep": f"{prefix}_beh.json", "beh.tsv a folder": f"{prefix}_beh.tsv",
             "frames.tsv a folder": f"{prefix}_frames.tsv"}[breakage]
    Path(f"{prefix}_beh.json").write_text("[" * 100000 + "]" * 100000 if "nested" in breakage
                                          else '{"status": "running"}')
    for kind in ("beh", "frames", "events"):
        table = Path(f"{prefix}_{kind}.tsv")
        if str(table) == named:
            table.mkdir()
        else:
            table.write_text("onset_s\tblock\n0.0\tb\n0.5")
    before = snapshot(tmp_path)
    assert main(["recover", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and named in err and "internal error" not in err and "Traceback" not in err
    assert snapshot(tmp_path) == before


def test_recover_refuses_an_empty_path_rather_than_recovering_the_working_directory(tmp_path, capsys, monkeypatch):
    sidecar = interrupted_run(tmp_path)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as raised:
        main(["recover", ""])
    assert raised.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "recover" in err and "path" in err
    assert json.loads(sidecar.read_text())["status"] == "running"


@pytest.mark.parametrize("exclusive", [True, False])
def test_a_probe_tells_a_live_run_from_an_interrupted_and_a_closed_one(tmp_path, exclusive):
    folder = run_folder(tmp_path, "P5", 1)
    live = RunRecorder(folder, "P5", 1, 1, {"block": "b"})
    interrupted = RunRecorder(folder, "P5", 1, 2, {"block": "b"})
    for handle, _ in interrupted._files.values():
        handle.close()  # as the operating system does when its process dies: the lock is free
    closed = RunRecorder(folder, "P5", 1, 3, {"block": "b"})
    closed.close()
    try:
        states = {}
        for recorder in (live, interrupted, closed):
            with probe_run(recorder.sidecar_path, exclusive) as (state, sidecar):
                states[recorder.sidecar["run"]] = (state, sidecar["status"])
        assert states == {1: ("live", "running"), 2: ("interrupted", "running"), 3: ("closed", "complete")}
    finally:
        live.close()


def test_a_probe_holds_the_runs_lock_until_its_block_ends(tmp_path):
    folder = run_folder(tmp_path, "P5", 1)
    recorder = RunRecorder(folder, "P5", 1, 1, {"block": "b"})
    for handle, _ in recorder._files.values():
        handle.close()
    with probe_run(recorder.sidecar_path, exclusive=True) as (state, _):
        assert state == "interrupted"
        with probe_run(recorder.sidecar_path, exclusive=False) as (again, _):
            assert again == "live"  # seen from another open file, the lock is taken
    with probe_run(recorder.sidecar_path, exclusive=False) as (state, _):
        assert state == "interrupted"


@pytest.mark.parametrize("kind", ["a pipe", "a device"])
def test_recover_refuses_a_sidecar_that_is_not_a_regular_file_before_opening_it(tmp_path, capsys, kind):
    folder = run_folder(tmp_path, "P6", 1)
    recorder = RunRecorder(folder, "P6", 1, 1, {"block": "b"})
    recorder.beh({"onset_s": 0.0, "error_mps2": 0.1})
    for handle, _ in recorder._files.values():
        handle.close()
    odd = folder / "sub-P6_ses-1_task-ecodrive_run-2_beh.json"
    if kind == "a pipe":
        os.mkfifo(odd)  # opened, it would wait for a writer for ever
    else:
        odd.symlink_to("/dev/zero")  # read whole, it would never end
    assert main(["recover", str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip().endswith(
        f"{odd}: not a readable sidecar (not a regular file); nothing was changed")
    assert json.loads(recorder.sidecar_path.read_text())["status"] == "running"
