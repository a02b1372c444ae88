"""``analyze`` under interruption and odd recordings: the old result or none, and one-line refusals."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from study.analysis.export import MANIFEST, RESULTS
from study.cli import main
from tests.test_analysis_runs import patch_sidecar
from tests.test_analyze_cli import analyzed, write_study

ROOT = Path(__file__).resolve().parents[1]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A study and one analysis of it: (root, out, the analysis's files)."""
    root = write_study(tmp_path_factory.mktemp("held") / "lab-data")
    out = root.parent / "analysis"
    status, _, _ = analyzed(["analyze", str(root), "--out", str(out)])
    assert status == 0
    return root, out, snapshot(out)


def test_the_manifest_names_every_file_the_analysis_wrote(study):
    _, out, files = study
    assert sorted(json.loads(files[MANIFEST])["files"]) == sorted(files)


@pytest.mark.parametrize("how, delays_s", [(signal.SIGTERM, (0.5, 3.0)), (signal.SIGKILL, (2.0, 4.0))],
                         ids=["sigterm", "sigkill"])
def test_an_analysis_killed_while_it_works_leaves_the_earlier_result_whole(study, tmp_path, how, delays_s):
    root, earlier, files = study
    for delay_s in delays_s:
        out = tmp_path / f"out-{delay_s}"
        out.mkdir()
        for name, data in files.items():
            (out / name).parent.mkdir(parents=True, exist_ok=True)
            (out / name).write_bytes(data)
        analyze = subprocess.Popen([sys.executable, "-m", "study.cli", "analyze", str(root), "--out", str(out),
                                    "--overwrite"], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(delay_s)
        analyze.send_signal(how)
        analyze.wait(timeout=60)
        now = snapshot(out)
        if now != files:  # it put its result in place before the signal: the new result, whole
            changed = {name for name in files if now.get(name) != files[name]}
            assert sorted(now) == sorted(files) and changed == {"report.md"}, f"killed after {delay_s} s: {changed}"
            assert f"--out {out}" in now["report.md"].decode(), "the report is not the new analysis's"
        if how != signal.SIGKILL:  # a process killed outright cannot clean up: the next analysis does
            assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "a temporary folder was left"
    assert main(["analyze", str(root), "--out", str(out), "--overwrite"]) == 0
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(f".{out.name}.")], "a temporary folder was left"


def test_an_interrupted_analysis_into_a_new_folder_leaves_none(study, tmp_path):
    root = study[0]
    out = tmp_path / "fresh"
    analyze = subprocess.Popen([sys.executable, "-m", "study.cli", "analyze", str(root), "--out", str(out)],
                               cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(2.0)
    analyze.send_signal(signal.SIGTERM)
    assert analyze.wait(timeout=60) in (0, 143)
    assert not out.exists() or sorted(json.loads((out / MANIFEST).read_text())["files"]) == sorted(snapshot(out))


def test_overwrite_replaces_only_what_an_analysis_wrote(study, tmp_path):
    root = study[0]
    out = tmp_path / "mine"
    (out / "figures" / "sketches").mkdir(parents=True)
    mine = {"notes.txt": b"my notes", "figures/photo.png": b"png", "figures/sketches/a.png": b"png"}
    for name, data in mine.items():
        (out / name).write_bytes(data)
    for _ in range(2):  # into a folder of the researcher's, then over the analysis written there
        assert analyzed(["analyze", str(root), "--out", str(out), "--overwrite"])[0] == 0
    assert {name: (out / name).read_bytes() for name in mine} == mine
    assert all((out / name).is_file() for name in RESULTS)


def test_an_out_linked_into_the_recordings_is_refused_before_anything_is_written_there(study, tmp_path, capsys):
    root = study[0]
    before = snapshot(root)
    link = tmp_path / "link"
    link.symlink_to(root / "sub-P01", target_is_directory=True)
    assert main(["analyze", str(root), "--out", str(link)]) == 2
    assert "inside the recordings" in capsys.readouterr().err
    assert snapshot(root) == before


@pytest.mark.parametrize("fields, named", [
    ({"seed": 18446744073709551616}, "field seed"), ({"run": 10**30}, "field run"),
    ({"position": 10**6}, "field position"), ({"position": 10**12}, "field position"),
    ({"mpg": 1.7e308}, "field mpg"), ({"group": -(10**20)}, "field group"),
    ({"condition": "x" * 500}, "field condition")])
def test_numbers_and_names_beyond_their_bounds_in_a_sidecar_are_refused_in_one_line(tmp_path, capsys, fields, named):
    root = write_study(tmp_path / "lab")
    patch_sidecar(next(root.rglob("*_run-2_beh.json")), **fields)
    assert main(["analyze", str(root), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and named in err, err
    assert not (tmp_path / "out").exists()


def test_a_run_number_beyond_64_bits_in_a_file_name_is_refused_in_one_line(tmp_path, capsys):
    root = write_study(tmp_path / "lab")
    for path in root.rglob("*_run-2_beh.*"):
        path.rename(path.with_name(path.name.replace("_run-2_", f"_run-{2**70}_")))
    assert main(["analyze", str(root), "--out", str(tmp_path / "out")]) == 2
    assert "not a run's file name" in capsys.readouterr().err


def test_a_condition_in_mathtext_is_drawn_as_plain_text(tmp_path):
    root = write_study(tmp_path / "lab")
    for path in root.rglob("*_beh.json"):
        if json.loads(path.read_text())["condition"] == "passive":
            patch_sidecar(path, condition="$$")
    assert analyzed(["analyze", str(root), "--out", str(tmp_path / "out"), "--contrast", "personalised-$$"])[0] == 0
    assert (tmp_path / "out" / "figures" / "condition_means.png").stat().st_size > 0


def test_a_failure_while_the_result_is_put_in_place_keeps_the_earlier_result(study, tmp_path, monkeypatch, capsys):
    root, _, files = study
    out = tmp_path / "kept"
    assert main(["analyze", str(root), "--out", str(out)]) == 0
    before = snapshot(out)
    real, calls = os.replace, []

    def failing(source, target):
        if ".analyze-" in str(source) and Path(target).parent.is_relative_to(out):  # putting a result file in place
            calls.append(target)
            if len(calls) == 3:
                raise PermissionError(13, "Permission denied")
        return real(source, target)

    monkeypatch.setattr(os, "replace", failing)
    assert main(["analyze", str(root), "--out", str(out), "--overwrite"]) == 2
    assert "the earlier result is kept" in capsys.readouterr().err and len(calls) == 3
    assert snapshot(out) == before


def test_a_folder_above_two_roots_holds_no_runs_of_its_own(study, tmp_path, capsys):
    (tmp_path / "roots").mkdir()
    (tmp_path / "roots" / "a").symlink_to(study[0], target_is_directory=True)
    write_study(tmp_path / "roots" / "b")
    assert main(["analyze", str(tmp_path / "roots"), "--out", str(tmp_path / "out")]) == 2
    assert "no runs" in capsys.readouterr().err
