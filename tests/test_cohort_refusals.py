"""A cohort decides every refusal before it touches the root: a tampered record, locks and
staging folders that are not what they should be, dataset files it cannot list a
participant in, and roots inside a dataset's participant folder (issue 31)."""

import hashlib
import json
import os
from pathlib import Path

import pytest

from study.cli import main
from study.recording.cohort_root import LOCK, RECORD, STAGING
from study.recording.dataset import LOCK_NAME

COHORT = ["cohort", "--synthetic", "perfect", "--participants", "1", "--duration", "0.5", "--workers", "1"]
A_HASH = "0" * 64


def snapshot(folder: Path) -> dict:
    """Every entry below ``folder``: its kind and, for files, the hash of its contents."""
    entries = {}
    for path in sorted(folder.rglob("*")):
        relative = str(path.relative_to(folder))
        if path.is_symlink():
            entries[relative] = "link:" + os.readlink(path)
        elif path.is_file():
            entries[relative] = hashlib.sha256(path.read_bytes()).hexdigest()
        else:
            entries[relative] = "folder" if path.is_dir() else "other"
    return entries


def refused_leaving_the_root_as_it_was(capsys, root: Path, *named: str, argv=COHORT) -> str:
    before = snapshot(root) if root.exists() else None
    assert main([*argv, "--out", str(root)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "internal error" not in err, err
    for text in named:
        assert text in err, err
    assert (snapshot(root) if root.exists() else None) == before
    return err


def with_record(root: Path, record: str) -> Path:
    (root / RECORD).parent.mkdir(parents=True)
    (root / RECORD).write_text(record)
    return root


@pytest.mark.parametrize("record", [
    '{"participants": {}, "configurations": []}',
    '{"participants": {}, "configurations": null}',
    '{"participants": null}',
    '{"participants": {"P01": "' + A_HASH + '"}, "configurations": {"' + A_HASH + '": {"duration_s": NaN}}}',
    '{"participants": {}, "configurations": {"' + A_HASH + '": {"duration_s": 1e309}}}',
    '{"participants": {"P01": "' + A_HASH + '"}, "configurations": {"' + A_HASH + '": {"duration_s": 2.0}}}',
    '{"participants": {"../P01": "' + A_HASH + '"}}',
    '{"participants": {}, "configurations": {"' + A_HASH + '": [1, 2]}}',
], ids=["configurations-a-list", "configurations-null", "participants-null", "a-nan", "1e309", "a-changed-hash",
        "a-label-with-a-path", "a-configuration-that-is-a-list"])
def test_a_tampered_record_is_refused_saying_how_to_start_afresh(tmp_path, capsys, record):
    root = with_record(tmp_path / "root", record)
    refused_leaving_the_root_as_it_was(capsys, root, "driverloop-cohort.json", "start afresh")


def test_a_lock_that_is_a_folder_is_refused(tmp_path, capsys):
    root = tmp_path / "root"
    (root / LOCK).mkdir(parents=True)
    refused_leaving_the_root_as_it_was(capsys, root, LOCK, "a folder")


def test_a_lock_that_is_a_dangling_link_is_refused(tmp_path, capsys):
    root = tmp_path / "root"
    root.mkdir()
    (root / LOCK).symlink_to(tmp_path / "nowhere")
    refused_leaving_the_root_as_it_was(capsys, root, LOCK, "symbolic link")


def test_a_staging_folder_that_is_a_file_is_refused_before_the_record_is_written(tmp_path, capsys):
    root = tmp_path / "root"
    root.mkdir()
    (root / STAGING).write_text("not a folder")
    refused_leaving_the_root_as_it_was(capsys, root, STAGING, "a file")


def test_a_dataset_lock_that_is_a_folder_is_refused(tmp_path, capsys):
    root = tmp_path / "root"
    (root / LOCK_NAME).mkdir(parents=True)
    refused_leaving_the_root_as_it_was(capsys, root, LOCK_NAME)


def test_a_participant_listed_in_another_group_is_refused_before_anything_is_written(tmp_path, capsys):
    root = tmp_path / "root"
    root.mkdir()
    (root / "participants.tsv").write_text("participant_id\tgroup\nsub-P01\t3\n")
    refused_leaving_the_root_as_it_was(capsys, root, "participants.tsv")


def test_a_dataset_description_that_is_not_json_is_refused(tmp_path, capsys):
    root = tmp_path / "root"
    root.mkdir()
    (root / "dataset_description.json").write_text("{not json")
    refused_leaving_the_root_as_it_was(capsys, root, "dataset_description.json")


def test_a_data_dictionary_that_is_a_fifo_is_refused(tmp_path, capsys):
    root = tmp_path / "root"
    root.mkdir()
    os.mkfifo(root / "task-ecodrive_events.json")
    refused_leaving_the_root_as_it_was(capsys, root, "task-ecodrive_events.json")


def test_a_refused_cohort_leaves_a_fresh_root_empty(tmp_path, capsys):
    root = tmp_path / "root"
    root.mkdir()
    (root / "dataset_description.json").mkdir()
    refused_leaving_the_root_as_it_was(capsys, root, "dataset_description.json")
    assert [p.name for p in root.iterdir()] == ["dataset_description.json"]


def dataset(root: Path) -> Path:
    (root / "sub-P01" / "ses-1").mkdir(parents=True)
    (root / "dataset_description.json").write_text(json.dumps({"Name": "another", "BIDSVersion": "1.9.0"}))
    return root


@pytest.mark.parametrize("inside", ["sub-P01", "sub-P01/ses-1", "sub-P02"])
@pytest.mark.parametrize("argv", [COHORT, ["session", "--participant", "P01", "--headless", "--synthetic",
                                           "perfect", "--duration", "0.5"]], ids=["cohort", "session"])
def test_a_root_inside_a_datasets_participant_folder_is_refused(tmp_path, capsys, inside, argv):
    outer = dataset(tmp_path / "outer")
    before = snapshot(outer)
    assert main([*argv, "--out", str(outer / inside)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and inside.split("/")[0] in err, err
    assert snapshot(outer) == before


def test_a_root_beside_a_dataset_named_like_a_participant_is_accepted(tmp_path):
    """Only a sub-* folder of a dataset is a participant's: one with no dataset above it is a root like any."""
    assert main([*COHORT, "--out", str(tmp_path / "sub-study")]) == 0
