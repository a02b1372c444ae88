"""The BIDS dataset files at a recordings root (docs/recording.md §5).

:func:`record_participant` creates or updates them at the start of every session, before
its first run is opened: it reads and checks them, so that a refusal leaves nothing
behind, then holds an exclusive ``flock`` on :data:`LOCK_NAME` while it reads and checks
them again and only then writes them; what each file holds and which of a
researcher's edits are kept is specified in docs/recording.md §5. :func:`read_participants`
reads ``participants.tsv`` for the session and the analysis, and
:func:`missing_dataset_files` names the files an analysis expects but does not find.
"""

import fcntl
import os
import re
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from sim.files import write_json_atomically, write_text_atomically
from study.errors import InputError
from study.recording.bids import TASK, participant_label
from study.recording.columns import BEH_COLUMN_DESCRIPTIONS, EVENT_COLUMN_DESCRIPTIONS
from study.recording.files import check_place, read_json_object, read_text

DATASET_NAME = "driverloop eco-driving lab recordings"
BIDS_VERSION = "1.9.0"
"""The BIDS version the root's files follow (sessions, ``beh`` data with events, ``GeneratedBy``
and a ``README.md`` are all defined by 1.9.0)."""
GENERATOR = "driverloop"
GENERATOR_DESCRIPTION = ("driverloop session: eco-driving advice on a simulated car's head-up display, "
                         "one run per block of the protocol")
DESCRIPTION_FILE = "dataset_description.json"
PARTICIPANTS_FILE = "participants.tsv"
PARTICIPANTS_SIDECAR = "participants.json"
TASK_METADATA = {"TaskName": TASK,
                 "TaskDescription": "driving a simulated car through signalised intersections, with eco-driving "
                                    "advice on a head-up display"}
"""The task's metadata, which BIDS recommends for behavioural runs."""
DATA_DICTIONARIES = {f"task-{TASK}_beh.json": {**TASK_METADATA, **BEH_COLUMN_DESCRIPTIONS},
                     f"task-{TASK}_events.json": EVENT_COLUMN_DESCRIPTIONS}
"""The runs' data dictionaries at the root, by file name (BIDS inheritance): the task's
metadata and the step log's columns, and the events' columns."""
README_FILE = "README.md"
README_NAMES = ("README", "README.md", "README.rst", "README.txt")
"""The names BIDS allows a README under: with any of them present none is written."""
BIDSIGNORE_FILE = ".bidsignore"
LOCK_NAME = ".driverloop.lock"
"""The lock file of :func:`record_participant`: a dotfile, which BIDS tools do not index; a
regular file, whose ``flock`` reaches the server of a root shared over NFS."""
BIDS_IGNORED = ("*_frames.tsv", "*_answers.tsv", "*_profile.json", "*_profile-*", LOCK_NAME)
"""Files driverloop writes that BIDS does not define: each run's per-frame log and
questionnaire answers, the participant's fitted profiles (``_profile.json``,
``_profile-2.json``, ...) and the lock. The profiles take two patterns because the
official validator (3.0.2) does not match ``*_profile*.json`` to them."""
REQUIRED_FILES = (DESCRIPTION_FILE, PARTICIPANTS_FILE)
"""The dataset files an analysis expects at the root (:func:`missing_dataset_files`)."""
PARTICIPANT_COLUMNS = ("participant_id", "group")
COLUMN_DESCRIPTIONS = {
    "participant_id": {"Description": "the participant's label, sub-<label> (driverloop session --participant); "
                                      "no names or other identifying data are recorded"},
    "group": {"Description": "counterbalancing group (row of the protocol's Williams square)"},
}
PARTICIPANT_ID = re.compile(r"sub-[0-9A-Za-z]+")
NOT_APPLICABLE = "n/a"
RECORDED_NOTHING = "nothing was recorded"
"""The last words of every refusal of :func:`record_participant`."""


def record_participant(root: Path, participant: str, group: int, software_version: str) -> None:
    """List ``participant`` in the dataset at ``root``, creating its dataset files if missing.

    Parameters
    ----------
    root : Path
        The recordings root (``driverloop session --out``); created if missing.
    participant : str
        The participant's label (``P07``; the row is ``sub-P07``).
    group : int
        Their counterbalancing group.
    software_version : str
        The driverloop version recording: ``dataset_description.json``'s ``GeneratedBy``
        names the newest version that recorded.

    Raises
    ------
    InputError
        An existing dataset file is malformed, or ``participants.tsv`` lists the
        participant in another group. Nothing is recorded then.
    """
    root = Path(root)
    participant_label(participant)
    root.mkdir(parents=True, exist_ok=True)
    _read_and_check(root, participant, group)  # a refusal leaves no lock file behind
    with _locked(root / LOCK_NAME):
        found = _read_and_check(root, participant, group)  # again: another session may have written since
        # everything read and checked: now written, each file atomically and only if it changes
        described = _described(found.description, software_version)
        if described != found.description:
            write_json_atomically(root / DESCRIPTION_FILE, described, indent=2, allow_nan=False)
        columns = {**COLUMN_DESCRIPTIONS, **(found.sidecar or {})}
        if columns != found.sidecar:
            write_json_atomically(root / PARTICIPANTS_SIDECAR, columns, indent=2, allow_nan=False)
        for name, existing in found.dictionaries.items():
            dictionary = {**DATA_DICTIONARIES[name], **(existing or {})}
            if dictionary != existing:
                write_json_atomically(root / name, dictionary, indent=2, allow_nan=False)
        if found.rows != found.table:
            header, body = found.rows
            write_text_atomically(root / PARTICIPANTS_FILE, "".join("\t".join(row) + "\n" for row in (header, *body)))
        if not any((root / name).exists() for name in README_NAMES):
            write_text_atomically(root / README_FILE, readme_text())
        patterns = {line.strip() for line in found.ignored.splitlines()}
        missing = [p for p in BIDS_IGNORED if p not in patterns]
        if missing:  # appended: a researcher's patterns and comments are kept
            kept = found.ignored if not found.ignored or found.ignored.endswith("\n") else found.ignored + "\n"
            write_text_atomically(root / BIDSIGNORE_FILE, kept + "".join(f"{p}\n" for p in missing))


@dataclass(frozen=True)
class _Found:
    """The dataset files at a root as read, and the participants table with the new participant."""

    description: dict | None
    sidecar: dict | None
    dictionaries: dict
    table: tuple | None
    rows: tuple
    ignored: str


def check_dataset(root: Path, participant: str, group: int) -> None:
    """InputError, as :func:`record_participant` would raise it, unless ``participant`` in
    ``group`` can be listed in the dataset at ``root``; reads only, creates nothing."""
    participant_label(participant)
    _read_and_check(Path(root), participant, group)


def _read_and_check(root: Path, participant: str, group: int) -> _Found:
    """Every dataset file at ``root``, read and checked (InputError naming the first that is not right)."""
    check_place(root / LOCK_NAME, "file", "the dataset's lock file", RECORDED_NOTHING)
    description_path = root / DESCRIPTION_FILE
    description = _read_json_object(description_path, "dataset description")
    _check_generated_by(description_path, description)
    sidecar = _read_json_object(root / PARTICIPANTS_SIDECAR, "participants sidecar")
    dictionaries = {name: _read_json_object(root / name, "data dictionary") for name in DATA_DICTIONARIES}
    table_path = root / PARTICIPANTS_FILE
    table = read_participants(table_path)
    rows = _with_participant(table_path, table, participant, group)
    ignored = _read_text(root / BIDSIGNORE_FILE, "BIDS ignore file") or ""
    return _Found(description, sidecar, dictionaries, table, rows, ignored)


def missing_dataset_files(root: Path) -> list[str]:
    """The names of the dataset files of :data:`REQUIRED_FILES` missing at ``root``.

    Recordings made before driverloop wrote them lack them: an analysis warns.
    """
    return [name for name in REQUIRED_FILES if not (Path(root) / name).is_file()]


def readme_text() -> str:
    """The README stub: the task, the layout, how to analyse (nothing about any participant)."""
    return f"""# {DATASET_NAME}

Recorded by `driverloop session` (task `ecodrive`): a participant drives a simulated car
through signalised intersections, with eco-driving advice shown on a head-up display.
Each session is a practice block and then the protocol's experimental blocks
(conditions `none`, `passive`, `personalised`, `paper-smpc`) in a counterbalanced order.

## Layout

- `participants.tsv`: one row per participant, `participant_id` and the counterbalancing
  `group` (described in `participants.json`). Only labels are recorded, never names.
- `task-ecodrive_beh.json`, `task-ecodrive_events.json`: what the columns of every run's
  step log and events mean, and their units.
- `sub-<label>/ses-<n>/beh/sub-<label>_ses-<n>_task-ecodrive_run-<r>_*`: one run per block:
  - `_beh.tsv`: one row per control step (speed, advice, applied control, fuel);
  - `_events.tsv`: what happened during the block (lights, pauses, the end);
  - `_beh.json`: the run's sidecar: block, condition, position in the session, seed,
    status (`complete`, `aborted`, or `running` while recorded) and the block's results;
  - `_frames.tsv`: one row per displayed frame (not a BIDS file; see `.bidsignore`).
- `sub-<label>/ses-<n>/beh/sub-<label>_ses-<n>_profile*.json`: the participant's fitted
  driver profile (not a BIDS file).

Sessions recorded by driverloop before it used the `beh/` folder have these files in
`sub-<label>/ses-<n>/` itself; driverloop reads both.

## Analysis

    driverloop recover ROOT          # close the runs a crash left open, as aborted
    driverloop analyze ROOT --out RESULTS

writes the runs table, the conditions' fuel economy, the contrasts between conditions
with their intervals, a report and figures (see `driverloop analyze --help`).
"""


def dataset_locked(root: Path):
    """The dataset's lock (:data:`LOCK_NAME`) held, for writing a dataset file that sessions share."""
    return _locked(Path(root) / LOCK_NAME)


@contextmanager
def _locked(path: Path):
    """Hold an exclusive ``flock`` on ``path`` (created if missing) for the block's duration."""
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as exc:
        raise InputError(f"{path}: cannot lock the dataset's files ({exc.strerror or exc}); "
                         "nothing was recorded") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError as exc:
            raise InputError(f"{path}: cannot lock the dataset's files ({exc.strerror or exc}); "
                             "nothing was recorded") from None
        yield
    finally:
        os.close(fd)  # releases the lock


def _read_text(path: Path, what: str, consequence: str = RECORDED_NOTHING,
               max_bytes: int | None = None) -> str | None:
    """``path``'s text (a byte-order mark dropped), None if it does not exist; InputError
    naming it if it is not a regular file (a pipe would hang the session, holding the
    lock) or cannot be read (:func:`study.recording.files.read_text`)."""
    return read_text(path, what, consequence, max_bytes, encoding="utf-8-sig")


def _read_json_object(path: Path, what: str) -> dict | None:
    """A strict JSON object from ``path`` (None if missing); InputError naming it if it is not one."""
    return read_json_object(path, what, RECORDED_NOTHING, strict=True, encoding="utf-8-sig")


def _check_generated_by(path: Path, description: dict | None) -> None:
    generated = (description or {}).get("GeneratedBy", [])
    if not (isinstance(generated, list) and all(isinstance(g, dict) for g in generated)):
        raise InputError(f"{path}: GeneratedBy: expected a list of objects (BIDS); nothing was recorded")


def _described(description: dict | None, software_version: str) -> dict:
    """The dataset description with driverloop's ``GeneratedBy`` entry at the newest version."""
    entry = {"Name": GENERATOR, "Version": software_version, "Description": GENERATOR_DESCRIPTION}
    if description is None:
        return {"Name": DATASET_NAME, "BIDSVersion": BIDS_VERSION, "DatasetType": "raw", "GeneratedBy": [entry]}
    generated = [dict(g) for g in description.get("GeneratedBy", [])]
    ours = [g for g in generated if g.get("Name") == GENERATOR]
    if not ours:
        generated.append(entry)
    elif _newer(software_version, ours[0].get("Version")):
        ours[0]["Version"] = software_version
    # a key the researcher removed that BIDS requires comes back; every other key is theirs
    return {"Name": DATASET_NAME, "BIDSVersion": BIDS_VERSION, **description, "GeneratedBy": generated}


def _newer(version: str, than) -> bool:
    """Whether ``version`` is newer than ``than`` (by release numbers; any change if either has none)."""
    if not isinstance(than, str):
        return True
    mine, theirs = _release(version), _release(than)
    if mine is None or theirs is None:
        return version != than
    return mine > theirs


def _release(version: str) -> tuple[int, ...] | None:
    match = re.match(r"v?([0-9]+(?:\.[0-9]+)*)", version)
    if match is None:
        return None
    numbers = [int(n) for n in match[1].split(".")]
    while len(numbers) > 1 and numbers[-1] == 0:
        numbers.pop()
    return tuple(numbers)


def read_participants(path: Path, consequence: str = RECORDED_NOTHING,
                      max_bytes: int | None = None) -> tuple[list[str], list[list[str]]] | None:
    """``participants.tsv`` as (header, rows) of cells, None if it does not exist.

    Parameters
    ----------
    path : Path
    consequence : str
        The last words of a refusal (``nothing was recorded``).
    max_bytes : int, optional
        The largest table read (no bound if None).

    Raises
    ------
    InputError
        One line naming ``path``: not a regular file, unreadable, or not a participants
        table (no ``participant_id`` first column, a column named twice, a ragged row, a
        ``participant_id`` that is not ``sub-<label>`` or is listed twice, a ``group``
        that is not an integer or ``n/a``).
    """
    text = _read_text(path, "participants table", consequence, max_bytes)
    if text is None:
        return None
    bad = f"{path}: not a participants table"
    lines = [line.rstrip("\r") for line in text.split("\n")]
    while lines and not lines[-1]:
        lines.pop()
    if not lines:
        raise InputError(f"{bad} (empty; expected a header starting with participant_id); {consequence}")
    header = lines[0].split("\t")
    if header[0] != "participant_id":
        raise InputError(f"{bad} (its first column is {header[0][:40]!r}, expected participant_id); "
                         f"{consequence}")
    if len(set(header)) != len(header):
        raise InputError(f"{bad} (a column is named twice); {consequence}")
    rows, seen = [], set()
    for number, line in enumerate(lines[1:], start=2):
        row = line.split("\t")
        if len(row) != len(header):
            raise InputError(f"{bad} (line {number} has {len(row)} cells, its header {len(header)}); "
                             f"{consequence}")
        if not PARTICIPANT_ID.fullmatch(row[0]):
            raise InputError(f"{bad} (line {number}: participant_id {row[0][:40]!r} is not sub-<label>); "
                             f"{consequence}")
        if row[0] in seen:
            raise InputError(f"{bad} (line {number}: {row[0]} is listed twice); {consequence}")
        if "group" in header and not _is_group(row[header.index("group")]):
            raise InputError(f"{bad} (line {number}: group {row[header.index('group')][:40]!r} is not an "
                             f"integer or n/a); {consequence}")
        seen.add(row[0])
        rows.append(row)
    return header, rows


def _is_group(cell: str) -> bool:
    return cell == NOT_APPLICABLE or re.fullmatch(r"[0-9]{1,9}", cell) is not None


def _with_participant(path: Path, table, participant: str, group: int) -> tuple[list[str], list[list[str]]]:
    """The table with ``participant``'s row: added (rows sorted), or kept if already there.

    A listed participant whose group is ``n/a`` gets this session's; one listed in another
    group is refused.
    """
    header, rows = table if table is not None else (list(PARTICIPANT_COLUMNS), [])
    header, rows = list(header), [list(r) for r in rows]
    if "group" not in header:
        header.append("group")
        rows = [[*r, NOT_APPLICABLE] for r in rows]
    column = header.index("group")
    pid = f"sub-{participant}"
    listed = [r for r in rows if r[0] == pid]
    if listed:
        recorded = listed[0][column]
        if recorded == NOT_APPLICABLE:
            listed[0][column] = str(group)
        elif int(recorded) != group:
            raise InputError(f"{path}: {pid} is listed in counterbalancing group {int(recorded)}, but this "
                             f"session's protocol puts them in group {group} (another protocol?); "
                             "nothing was recorded")
        return header, rows
    row = [NOT_APPLICABLE] * len(header)
    row[0], row[column] = pid, str(group)
    return header, sorted([*rows, row], key=lambda r: natural_key(r[0]))


def natural_key(label: str) -> list:
    """A sort key that puts sub-P2 before sub-P10 (``participants.tsv``'s rows, the phenotype tables')."""
    return [(0, int(part), "") if part.isdigit() else (1, 0, part) for part in re.split(r"([0-9]+)", label)]
