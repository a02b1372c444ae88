"""The recordings root is a BIDS dataset (docs/design.md §12.4): its files are created and
updated by every session, safely when sessions record at the same time, and pybids and the
BIDS validator read what a real session wrote."""

import fcntl
import fnmatch
import json
import multiprocessing
import os
import re
import tempfile
import threading
import time
from pathlib import Path

import bids
import bidsschematools.schema
import pytest
from bids_validator import BIDSValidator
from hypothesis import given, settings, strategies as st

from study.cli import main
from study.errors import InputError
from study.lab import session as lab_session
from study.lab.protocol import load_protocol
from study.recording.columns import BEH_COLUMNS, EVENT_COLUMNS
from study.recording.dataset import (BIDS_IGNORED, BIDS_VERSION, DATA_DICTIONARIES, DATASET_NAME, LOCK_NAME, README_FILE,
                                     missing_dataset_files, record_participant)
from study.recording.protocol import CONDITIONS

SCHEMA = bidsschematools.schema.load_schema()


def table(root: Path) -> list[list[str]]:
    """participants.tsv as rows of cells, its header first."""
    return [line.split("\t") for line in (root / "participants.tsv").read_text().splitlines()]


def snapshot(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` and its bytes, but the lock file, which records nothing (it stays, empty)."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != LOCK_NAME}


def ignored(path: Path, patterns) -> bool:
    """Whether a .bidsignore pattern matches ``path`` (patterns without a slash match a name at any depth)."""
    return any(fnmatch.fnmatch(path.name, pattern) for pattern in patterns)


def test_a_new_root_gets_the_dataset_files_bids_describes(tmp_path):
    assert missing_dataset_files(tmp_path) == ["dataset_description.json", "participants.tsv"]
    record_participant(tmp_path, "P07", 1, "0.1.0")
    assert missing_dataset_files(tmp_path) == []
    description = json.loads((tmp_path / "dataset_description.json").read_text())
    rule = SCHEMA["rules"]["json"]["dataset"]["dataset_description"]["fields"]
    assert {k for k, level in rule.items() if level == "required"} <= set(description) <= set(rule)
    assert description["Name"] == DATASET_NAME and description["BIDSVersion"] == BIDS_VERSION
    assert description["DatasetType"] in SCHEMA["objects"]["metadata"]["DatasetType"]["enum"]
    assert [(g["Name"], g["Version"]) for g in description["GeneratedBy"]] == [("driverloop", "0.1.0")]
    assert table(tmp_path) == [["participant_id", "group"], ["sub-P07", "1"]]
    columns = json.loads((tmp_path / "participants.json").read_text())
    assert set(columns) == {"participant_id", "group"} and "Williams square" in columns["group"]["Description"]
    readme = (tmp_path / README_FILE).read_text()
    assert "ecodrive" in readme and "driverloop analyze" in readme and "sub-<label>" in readme
    assert (tmp_path / ".bidsignore").read_text().splitlines() == list(BIDS_IGNORED)


def test_the_participant_id_is_a_bids_label_and_nothing_else_about_them_is_written(tmp_path):
    record_participant(tmp_path, "P07", 1, "0.1.0")
    assert re.fullmatch(SCHEMA["objects"]["columns"]["participant_id"]["pattern"], table(tmp_path)[1][0])
    assert table(tmp_path) == [["participant_id", "group"], ["sub-P07", "1"]]  # the label and the group only


def test_the_dataset_files_are_as_readable_as_the_runs_under_the_labs_umask(tmp_path):
    previous = os.umask(0o022)
    try:
        record_participant(tmp_path, "P07", 1, "0.1.0")
    finally:
        os.umask(previous)
    modes = {p.name: oct(p.stat().st_mode & 0o777) for p in tmp_path.iterdir()}
    assert modes == {name: oct(0o644) for name in ("dataset_description.json", "participants.tsv", "participants.json",
                                                   *DATA_DICTIONARIES, README_FILE, ".bidsignore", LOCK_NAME)}


def test_the_data_dictionaries_describe_every_column_of_the_step_logs_and_events(tmp_path):
    record_participant(tmp_path, "P07", 1, "0.1.0")
    beh, events = (json.loads((tmp_path / name).read_text())
                   for name in ("task-ecodrive_beh.json", "task-ecodrive_events.json"))
    assert beh.pop("TaskName") == "ecodrive" and beh.pop("TaskDescription")  # BIDS recommends them for beh
    assert list(beh) == list(BEH_COLUMNS) and list(events) == list(EVENT_COLUMNS)
    for column, description in {**beh, **events}.items():
        assert set(description) <= {"Description", "Units", "Levels"} and description["Description"], column
        if column.endswith(("_s", "_m", "_mps", "_mps2", "_ms", "_ml")) or column in ("onset", "duration"):
            assert "Units" in description, column  # a unit in its name is a unit in its description
    assert tuple(beh["condition"]["Levels"]) == CONDITIONS


def test_a_researchers_column_descriptions_are_kept_and_missing_ones_added(tmp_path):
    record_participant(tmp_path, "P01", 1, "0.1.0")
    path = tmp_path / "task-ecodrive_events.json"
    edited = {"detail": {"Description": "our words"}, "rater": {"Description": "who coded it"}}
    path.write_text(json.dumps(edited))
    record_participant(tmp_path, "P02", 2, "0.1.0")
    document = json.loads(path.read_text())
    assert document["detail"] == edited["detail"] and document["rater"] == edited["rater"]
    assert set(document) == {*EVENT_COLUMNS, "rater"}


def test_a_malformed_data_dictionary_is_refused_naming_it_with_nothing_recorded(tmp_path):
    path = tmp_path / "task-ecodrive_beh.json"
    path.write_text('["onset_s"]')
    with pytest.raises(InputError, match="expected a JSON object") as refused:
        record_participant(tmp_path, "P02", 2, "0.1.0")
    assert str(refused.value).startswith(f"{path}: ") and "\n" not in str(refused.value)
    assert snapshot(tmp_path) == {"task-ecodrive_beh.json": b'["onset_s"]'}


def test_a_second_participant_is_added_and_the_earlier_rows_are_kept(tmp_path):
    record_participant(tmp_path, "P10", 4, "0.1.0")
    (tmp_path / "participants.tsv").write_text("participant_id\tgroup\thandedness\nsub-P10\t4\tleft\n")
    record_participant(tmp_path, "P2", 2, "0.1.0")
    record_participant(tmp_path, "P01", 1, "0.1.0")
    assert table(tmp_path) == [["participant_id", "group", "handedness"], ["sub-P01", "1", "n/a"],
                               ["sub-P2", "2", "n/a"], ["sub-P10", "4", "left"]]


def test_a_participant_already_listed_keeps_their_row_and_no_file_is_rewritten(tmp_path):
    record_participant(tmp_path, "P03", 3, "0.1.0")
    before = snapshot(tmp_path)
    mtimes = {p: os.stat(tmp_path / p).st_mtime_ns for p in before}
    time.sleep(0.01)
    record_participant(tmp_path, "P03", 3, "0.1.0")
    assert snapshot(tmp_path) == before
    assert {p: os.stat(tmp_path / p).st_mtime_ns for p in before} == mtimes


def test_a_listed_participant_without_a_group_gets_this_sessions(tmp_path):
    (tmp_path / "participants.tsv").write_text("participant_id\tage\nsub-P03\tn/a\n")
    record_participant(tmp_path, "P03", 3, "0.1.0")
    assert table(tmp_path) == [["participant_id", "age", "group"], ["sub-P03", "n/a", "3"]]


def test_a_group_conflict_is_refused_naming_the_file_and_participant_with_nothing_changed(tmp_path):
    (tmp_path / "participants.tsv").write_text("participant_id\tgroup\nsub-P03\t5\n")
    before = snapshot(tmp_path)
    with pytest.raises(InputError) as refused:
        record_participant(tmp_path, "P03", 3, "0.1.0")
    message = str(refused.value)
    assert "\n" not in message and str(tmp_path / "participants.tsv") in message and "sub-P03" in message
    assert "group 5" in message and "group 3" in message
    assert snapshot(tmp_path) == before  # no description, README or sidecar either


def test_a_session_whose_participant_is_listed_in_another_group_records_nothing(tmp_path, capsys):
    (tmp_path / "participants.tsv").write_text("participant_id\tgroup\nsub-P01\t5\n")
    before = snapshot(tmp_path)
    assert main(["session", "--participant", "P01", "--headless", "--synthetic", "perfect", "--duration", "5",
                 "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "participants.tsv" in err and "sub-P01" in err
    assert snapshot(tmp_path) == before and not (tmp_path / "sub-P01").exists()


@pytest.mark.parametrize("text, why", [
    ("", "empty"),
    ("subject\tgroup\nsub-P01\t1\n", "first column"),
    ("participant_id\tgroup\nsub-P01\t1\textra\n", "line 2 has 3 cells"),
    ("participant_id\tgroup\nsub-P01\t1\nsub-P01\t1\n", "listed twice"),
    ("participant_id\tgroup\nP01\t1\n", "sub-<label>"),
    ("participant_id\tgroup\nsub-P01\tfirst\n", "not an integer"),
    ("participant_id\tgroup\tgroup\nsub-P01\t1\t1\n", "named twice"),
    (b"participant_id\tgroup\nsub-P\xe901\t1\n", "UTF-8"),
])
def test_a_malformed_participants_table_is_refused_naming_it_with_nothing_recorded(tmp_path, text, why):
    path = tmp_path / "participants.tsv"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    before = snapshot(tmp_path)
    with pytest.raises(InputError, match=why) as refused:
        record_participant(tmp_path, "P02", 2, "0.1.0")
    assert str(refused.value).startswith(f"{path}: ") and "\n" not in str(refused.value)
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("text, why", [
    ('{"Name": "x",', "not JSON"),
    ('["Name"]', "expected a JSON object"),
    ('{"Name": "x", "BIDSVersion": "1.9.0", "GeneratedBy": {"Name": "driverloop"}}', "GeneratedBy"),
    ("[" * 100_000, "nested too deep"),
    ('{"Name": "x", "BIDSVersion": "1.9.0", "Funding": NaN}', "NaN is not a JSON number"),
])
def test_a_malformed_dataset_description_is_refused_naming_it_with_nothing_recorded(tmp_path, text, why):
    path = tmp_path / "dataset_description.json"
    path.write_text(text)
    with pytest.raises(InputError, match=why) as refused:
        record_participant(tmp_path, "P02", 2, "0.1.0")
    assert str(refused.value).startswith(f"{path}: ") and "\n" not in str(refused.value)
    assert snapshot(tmp_path) == {"dataset_description.json": text.encode()}


@pytest.mark.parametrize("name", ["README", "README.md", "README.txt"])
def test_a_researchers_readme_is_never_overwritten(tmp_path, name):
    (tmp_path / name).write_text("Our study. Contact the lab, not the software.\n")
    record_participant(tmp_path, "P01", 1, "0.1.0")
    record_participant(tmp_path, "P02", 2, "0.1.0")
    assert (tmp_path / name).read_text() == "Our study. Contact the lab, not the software.\n"
    assert [p.name for p in tmp_path.glob("README*")] == [name]


def test_the_researchers_edits_of_the_description_are_kept_and_the_newest_version_is_named(tmp_path):
    record_participant(tmp_path, "P01", 1, "0.1.0")
    path = tmp_path / "dataset_description.json"
    edited = {**json.loads(path.read_text()), "Name": "Eco-driving HUD study 2025", "License": "CC0",
              "Authors": ["The lab"]}
    edited["GeneratedBy"].insert(0, {"Name": "Manual", "Description": "README written by hand"})
    path.write_text(json.dumps(edited))
    record_participant(tmp_path, "P02", 2, "0.2.0")
    newer = json.loads(path.read_text())
    assert {k: v for k, v in newer.items() if k != "GeneratedBy"} == {k: v for k, v in edited.items()
                                                                      if k != "GeneratedBy"}
    assert [(g["Name"], g.get("Version")) for g in newer["GeneratedBy"]] == [("Manual", None),
                                                                             ("driverloop", "0.2.0")]
    record_participant(tmp_path, "P03", 3, "0.1.9")  # an older install recording too
    assert json.loads(path.read_text()) == newer


def test_the_researchers_bidsignore_patterns_are_kept(tmp_path):
    (tmp_path / ".bidsignore").write_text("# our eye tracker\n*_gaze.csv")
    record_participant(tmp_path, "P01", 1, "0.1.0")
    assert (tmp_path / ".bidsignore").read_text().splitlines() == ["# our eye tracker", "*_gaze.csv",
                                                                  *BIDS_IGNORED]


def test_a_session_waits_for_another_sessions_lock_on_the_dataset_files(tmp_path):
    lock = os.open(tmp_path / LOCK_NAME, os.O_RDWR | os.O_CREAT)
    fcntl.flock(lock, fcntl.LOCK_EX)
    recording = threading.Thread(target=record_participant, args=(tmp_path, "P01", 1, "0.1.0"))
    recording.start()
    time.sleep(0.3)
    assert recording.is_alive() and not (tmp_path / "participants.tsv").exists()
    os.close(lock)
    recording.join(timeout=10)
    assert table(tmp_path)[1:] == [["sub-P01", "1"]]


def record_many(root: str, worker: int, start) -> None:
    start.wait()
    for k in range(5):
        record_participant(Path(root), f"W{worker}N{k}", worker, f"0.{worker}.0")


def test_sessions_recording_at_the_same_time_lose_no_participant(tmp_path):
    context = multiprocessing.get_context("fork")
    start = context.Barrier(8)
    workers = [context.Process(target=record_many, args=(str(tmp_path), w, start)) for w in range(8)]
    for w in workers:
        w.start()
    for w in workers:
        w.join(timeout=60)
    assert [w.exitcode for w in workers] == [0] * 8
    rows = table(tmp_path)[1:]
    assert sorted(map(tuple, rows)) == sorted((f"sub-W{w}N{k}", str(w)) for w in range(8) for k in range(5))
    description = json.loads((tmp_path / "dataset_description.json").read_text())
    assert [(g["Name"], g["Version"]) for g in description["GeneratedBy"]] == [("driverloop", "0.7.0")]
    assert not [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.from_regex(r"[A-Za-z]{1,3}[0-9]{1,3}", fullmatch=True), st.integers(0, 5)),
                min_size=1, max_size=8, unique_by=lambda p: p[0]), st.randoms())
def test_the_table_lists_every_participant_once_whatever_order_they_came_in(participants, rng):
    orders = [list(participants), rng.sample(participants, len(participants))]
    tables = []
    for order in orders:
        with tempfile.TemporaryDirectory() as root:
            for label, group in order + order[:2]:  # a participant's later sessions change nothing
                record_participant(Path(root), label, group, "0.1.0")
            tables.append(table(Path(root)))
    assert tables[0] == tables[1]
    assert sorted(map(tuple, tables[0][1:])) == sorted((f"sub-{p}", str(g)) for p, g in participants)


# --- real sessions --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def two_sessions(tmp_path_factory):
    """P01's then P02's session on one root, each run's opening noting whether its participant was listed."""
    root = tmp_path_factory.mktemp("lab")
    listed_at_open = []
    real = lab_session.open_next_run

    def spying(folder, session_folder, participant, *args):
        rows = table(root)[1:] if (root / "participants.tsv").exists() else []
        listed_at_open.append(any(r[0] == f"sub-{participant}" for r in rows))
        return real(folder, session_folder, participant, *args)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(lab_session, "open_next_run", spying)
        statuses = [main(["session", "--participant", p, "--headless", "--synthetic", "perfect", "--duration", "5",
                          "--out", str(root)]) for p in ("P01", "P02")]
    return root, statuses, listed_at_open


def test_two_sessions_one_after_the_other_list_both_participants_in_their_groups(two_sessions):
    root, statuses, listed_at_open = two_sessions
    assert statuses == [0, 0]
    protocol = load_protocol("default")
    assert table(root) == [["participant_id", "group"], ["sub-P01", str(protocol.order_for(1)[0])],
                           ["sub-P02", str(protocol.order_for(2)[0])]]
    runs = len(protocol.blocks) + 1
    assert listed_at_open == [True] * 2 * runs  # listed before their first run was opened


def test_a_session_records_its_runs_in_the_beh_datatype_folder(two_sessions):
    root, _, _ = two_sessions
    runs = len(load_protocol("default").blocks) + 1
    assert sorted(str(p.relative_to(root).parent) for p in root.glob("sub-*/**/*_beh.json")) == \
        ["sub-P01/ses-1/beh"] * runs + ["sub-P02/ses-1/beh"] * runs
    assert sorted(p.name for p in root.glob("sub-*/ses-*/*") if p.is_file()) == []  # nothing beside beh/


def test_pybids_indexes_every_run_of_the_sessions(two_sessions):
    root, _, _ = two_sessions
    layout = bids.BIDSLayout(root, validate=True)
    assert layout.get_subjects() == ["P01", "P02"]
    beh = layout.get(suffix="beh", extension=".tsv", datatype="beh")
    sidecars = sorted(root.glob("sub-*/ses-*/beh/*_beh.json"))
    runs = 2 * (len(load_protocol("default").blocks) + 1)
    assert len(sidecars) == runs and sorted(Path(f.path) for f in beh) == [p.with_suffix(".tsv") for p in sidecars]
    assert {f.entities["task"] for f in beh} == {"ecodrive"} and {f.entities["session"] for f in beh} == {"1"}
    assert len(layout.get(suffix="events", extension=".tsv", datatype="beh")) == runs


def test_the_root_data_dictionaries_apply_to_every_run_and_name_every_event_recorded(two_sessions):
    root, _, _ = two_sessions
    layout = bids.BIDSLayout(root, validate=True)
    for events in layout.get(suffix="events", extension=".tsv"):
        levels = layout.get_metadata(events.path)["trial_type"]["Levels"]  # inherited from the root
        recorded = {line.split("\t")[2] for line in Path(events.path).read_text().splitlines()[1:]}
        assert recorded and recorded <= set(levels), events.path
    metadata = layout.get_metadata(beh_path := layout.get(suffix="beh", extension=".tsv")[0].path)
    assert metadata["speed_mps"]["Units"] == "m/s"  # the root's, merged with the run's sidecar
    assert metadata["status"] == json.loads(Path(beh_path.replace(".tsv", ".json")).read_text())["status"]


def test_the_validator_accepts_every_file_a_session_writes_that_bidsignore_does_not_list(two_sessions):
    root, _, _ = two_sessions
    patterns = (root / ".bidsignore").read_text().split()
    written = [p for p in root.rglob("*") if p.is_file() and p.name != ".bidsignore"]  # .bidsignore: BIDS's own
    validator = BIDSValidator()
    rejected = [p for p in written if not ignored(p, patterns) and not validator.is_bids(f"/{p.relative_to(root)}")]
    assert rejected == []
    beh = "sub-P01/ses-1/beh"
    elsewhere = [Path(f"{beh}/sub-P01_ses-1_task-ecodrive_run-2_answers.tsv"),  # what these sessions do not write
                 Path(f"{beh}/sub-P01_ses-1_profile-2.json")]
    for pattern in BIDS_IGNORED:  # and each pattern is needed: it lists files BIDS does not accept
        matched = [p.relative_to(root) for p in written if fnmatch.fnmatch(p.name, pattern)] + [
            p for p in elsewhere if fnmatch.fnmatch(p.name, pattern)]
        assert matched and not any(validator.is_bids(f"/{p}") for p in matched), pattern


@pytest.mark.parametrize("name", ["participants.tsv", "dataset_description.json", "participants.json",
                                  "task-ecodrive_events.json", ".bidsignore"])
def test_a_dataset_file_that_is_a_pipe_is_refused_before_it_is_opened_with_nothing_recorded(tmp_path, name):
    path = tmp_path / name
    os.mkfifo(path)  # opened, it would wait for a writer for ever, with the root's lock held
    with pytest.raises(InputError) as refused:
        record_participant(tmp_path, "P02", 2, "0.1.0")
    assert str(refused.value).startswith(f"{path}: not a readable ") and "(not a regular file)" in str(refused.value)
    assert str(refused.value).endswith("; nothing was recorded") and "\n" not in str(refused.value)
    assert snapshot(tmp_path) == {}
