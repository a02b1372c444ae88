"""Sessions and ``recover`` under bad input and concurrency: refused before touching, never colliding."""

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from study.cli import main
from study.recording.bids import EVENTS, FRAMES, SIDECAR, STEP_LOG, RunName, find_runs, run_folder
from study.recording.recorder import RunRecorder

ROOT = Path(__file__).resolve().parents[1]
QUICK_PROTOCOL = """name = "quick"
lead_vehicle_gap_m = 0.0
[practice]
name = "practice"
condition = "none"
duration_s = 2.0
[[blocks]]
name = "drive"
condition = "none"
duration_s = 2.0
"""
"""Two blocks without advice: no planner starts, so many sessions fit on two cores."""


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def session(root: Path, protocol: Path, participant: str = "P01") -> list[str]:
    return ["session", "--participant", participant, "--headless", "--synthetic", "perfect", "--protocol",
            str(protocol), "--out", str(root)]


@pytest.fixture
def protocol(tmp_path) -> Path:
    path = tmp_path / "quick.toml"
    path.write_text(QUICK_PROTOCOL)
    return path


def crashed_run(root: Path, sidecar: dict | None = None, steps: bytes = b"") -> Path:
    """A run whose recorder died mid-line: its sidecar says running and nobody holds its lock."""
    recorder = RunRecorder(run_folder(root, "P01", 1), "P01", 1, 1, {"block": "drive", "condition": "none"})
    recorder.beh({"onset_s": 0.0, "step": 0})
    recorder.beh({"onset_s": 0.5, "step": 1})
    recorder.sync()
    for handle, _ in recorder._files.values():  # the process "dies": its files close, its lock goes
        handle.close()
    with open(recorder.step_log, "ab") as handle:
        handle.write(b"1.0\tpartial-li" + steps)
    if sidecar is not None:
        recorder.sidecar_path.write_text(json.dumps({**json.loads(recorder.sidecar_path.read_text()), **sidecar}))
    return recorder.sidecar_path


def test_eight_sessions_of_one_participant_at_once_all_record_distinct_runs(tmp_path, protocol):
    root = tmp_path / "lab"
    command = [sys.executable, "-m", "study.cli", *session(root, protocol)]
    with ThreadPoolExecutor(8) as pool:
        done = list(pool.map(lambda _: subprocess.run(command, cwd=ROOT, capture_output=True, text=True), range(8)))
    assert [d.returncode for d in done] == [0] * 8, [d.stderr[-300:] for d in done if d.returncode]
    runs = find_runs(root)
    assert sorted(r.name.run for r in runs) == list(range(1, 17))
    assert all(json.loads(r.sidecar.read_text())["status"] == "complete" for r in runs)
    assert (root / "participants.tsv").read_text().splitlines() == ["participant_id\tgroup", "sub-P01\t1"]
    profiles = sorted(p.name for p in run_folder(root, "P01", 1).glob("*_profile*.json"))
    assert len(profiles) in (0, 8)


@pytest.mark.parametrize("in_the_way", ["sub-P01", "sub-P01/ses-1", "sub-P01/ses-1/beh"])
def test_a_file_in_the_way_of_the_run_folder_is_refused_before_the_dataset_files(tmp_path, protocol, capsys,
                                                                                  in_the_way):
    root = tmp_path / "lab"
    (root / in_the_way).parent.mkdir(parents=True, exist_ok=True)
    (root / in_the_way).write_text("not a folder")
    before = snapshot(root)
    assert main(session(root, protocol)) == 2
    assert "a file is in the way" in capsys.readouterr().err
    assert snapshot(root) == before


def test_a_refused_session_leaves_no_lock_file(tmp_path, protocol):
    root = tmp_path / "lab"
    root.mkdir()
    (root / "participants.tsv").write_text("not a participants table\n")
    assert main(session(root, protocol)) == 2
    assert sorted(p.name for p in root.iterdir()) == ["participants.tsv"]


def test_an_orphan_step_log_takes_its_run_number_and_recover_says_what_to_do(tmp_path, protocol, capsys):
    root = tmp_path / "lab"
    orphan = run_folder(root, "P01", 1) / RunName("P01", 1, 1).file(STEP_LOG)
    orphan.parent.mkdir(parents=True)
    orphan.write_text("onset_s\n")
    assert main(session(root, protocol)) == 0
    assert sorted(r.name.run for r in find_runs(root)) == [1, 2, 3]
    capsys.readouterr()
    assert main(["recover", str(root)]) == 0
    err = capsys.readouterr().err
    assert str(orphan) in err and "move it out of the recordings" in err


def test_recover_twice_gives_the_files_recover_once_gives(tmp_path):
    sidecar = crashed_run(tmp_path)
    assert main(["recover", str(tmp_path)]) == 0
    once = snapshot(tmp_path)
    assert main(["recover", str(tmp_path)]) == 0
    assert snapshot(tmp_path) == once
    closed = json.loads(sidecar.read_text())
    assert closed["status"] == "aborted" and closed["beh_rows"] == 2


def test_a_recovery_cut_short_before_its_sidecar_is_finished_by_the_next_without_a_second_event(tmp_path):
    sidecar = crashed_run(tmp_path)
    running = sidecar.read_text()
    assert main(["recover", str(tmp_path)]) == 0
    sidecar.write_text(running)  # as if recover had died just before it wrote the sidecar
    assert main(["recover", str(tmp_path)]) == 0
    events = sidecar.with_name(sidecar.name.replace(SIDECAR, EVENTS)).read_text().splitlines()
    assert [line.split("\t")[2] for line in events[1:]].count("aborted") == 1


@pytest.mark.parametrize("spoil, named", [
    (lambda sidecar: sidecar.write_text(sidecar.read_text().replace('"block"', '"nan": NaN, "block"')), "NaN"),
    (lambda sidecar: sidecar.with_name(sidecar.name.replace(SIDECAR, FRAMES)).write_bytes(b"onset_s\n\xff\xfe\n"),
     "not UTF-8"),
], ids=["nan-sidecar", "latin-1-frames"])
def test_recover_refuses_what_it_cannot_finish_before_changing_anything(tmp_path, capsys, spoil, named):
    sidecar = crashed_run(tmp_path)
    spoil(sidecar)
    before = snapshot(tmp_path)
    for _ in range(2):
        assert main(["recover", str(tmp_path)]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and named in err and "nothing was changed" in err, err
        assert snapshot(tmp_path) == before


@pytest.mark.parametrize("path", ["/dev/null"])
def test_recover_refuses_a_device(path, capsys):
    assert main(["recover", path]) == 2
    assert "not a run's file nor a folder" in capsys.readouterr().err


def test_a_protocol_seed_beyond_the_seed_limit_is_refused(tmp_path, capsys):
    path = tmp_path / "big.toml"
    path.write_text(QUICK_PROTOCOL.replace('name = "drive"', 'name = "drive"\nseed = 18446744073709551616'))
    assert main(session(tmp_path / "lab", path)) == 2
    assert "seed" in capsys.readouterr().err
    assert not (tmp_path / "lab").exists() or not any((tmp_path / "lab").iterdir())


def test_the_step_log_of_a_crashed_run_keeps_its_whole_lines(tmp_path):
    sidecar = crashed_run(tmp_path)
    assert main(["recover", str(tmp_path)]) == 0
    beh = sidecar.with_name(sidecar.name.replace(SIDECAR, STEP_LOG)).read_bytes()
    assert beh.endswith(b"\n") and b"partial-li" not in beh and os.path.getsize(sidecar) > 0


def test_recover_refuses_a_step_log_that_is_a_pipe_at_once(tmp_path, capsys):
    sidecar = crashed_run(tmp_path)
    step_log = sidecar.with_name(sidecar.name.replace(SIDECAR, STEP_LOG))
    step_log.unlink()
    os.mkfifo(step_log)  # opened blocking, it would wait for a writer for ever
    assert main(["recover", str(tmp_path)]) == 2
    assert "not a regular file" in capsys.readouterr().err


def test_recover_refuses_a_table_that_is_a_broken_link(tmp_path, capsys):
    sidecar = crashed_run(tmp_path)
    frames = sidecar.with_name(sidecar.name.replace(SIDECAR, FRAMES))
    frames.unlink()
    frames.symlink_to(tmp_path / "gone.tsv")
    before = snapshot(tmp_path)
    assert main(["recover", str(tmp_path)]) == 2
    assert "broken link" in capsys.readouterr().err and snapshot(tmp_path) == before


def test_recover_closes_a_run_whose_last_line_was_cut_inside_a_character(tmp_path):
    sidecar = crashed_run(tmp_path)
    events = sidecar.with_name(sidecar.name.replace(SIDECAR, EVENTS))
    with open(events, "ab") as handle:
        handle.write("0.2\t0\tdevice_lost\tcontrôleur".encode()[:-1])  # the crash cut the ô in two
    assert main(["recover", str(tmp_path)]) == 0
    assert events.read_text(encoding="utf-8").splitlines()[-1].split("\t")[2] == "aborted"


def test_a_protocol_path_with_braces_is_named_in_one_line(tmp_path, capsys):
    assert main(session(tmp_path / "lab", tmp_path / "p{1}.toml")) == 2
    assert "p{1}.toml: no such file" in capsys.readouterr().err
