"""A recordings root that a cohort writes into: what it holds, what to run, and putting a participant in place.

The cohort's record, ``code/driverloop-cohort.json`` (the ``code/`` folder is where BIDS
keeps what made a dataset), holds the command, the configuration and its hash, and each
participant's configuration hash (docs/recording.md §7). A participant's files arrive
whole from a worker; the client writes them into a staging folder inside the root, notes
the participant in the record, and only then renames the folder into place, so a cohort
killed at any moment leaves each participant either whole or absent, and a rerun skips
exactly the participants that are whole and recorded with the same configuration
(docs/design.md §13.2). One cohort writes into a root at a time (a lock on
``.driverloop-cohort.lock``).
"""

import fcntl
import json
import math
import os
import re
import shutil
from pathlib import Path

from sim import software_version
from sim.files import write_json_atomically
from study.errors import InputError
from study.fingerprint import configuration_hash, first_difference, short
from study.recording.bids import SIDECAR, find_runs
from study.recording.dataset import check_dataset, record_participant
from study.recording.files import check_place, read_json_object, read_sidecar
from study.recording.phenotype import restore_phenotype

RECORD = Path("code") / "driverloop-cohort.json"
"""The cohort's record, relative to the root."""
STAGING = ".driverloop-cohort-staging"
"""Where a participant's files are written before they are renamed into place (a dotfolder: BIDS ignores it)."""
LOCK = ".driverloop-cohort.lock"
MAX_RECORD_BYTES = 16 * 1024 * 1024
"""The largest cohort record read: a thousand participants' configurations take far less."""
AFRESH = ("nothing was run (to start afresh, choose another --out, or remove the root's code/ and sub-* "
          "folders)")
"""The end of every refusal of a root's cohort files: what a researcher can do."""
HASH = re.compile(r"[0-9a-f]{64}")
LABEL = re.compile(r"[0-9A-Za-z]{1,64}")


class CohortRoot:
    """The root ``root`` of a cohort of protocol ``protocol_name`` with ``configuration``.

    Use it as a context manager: entering takes the root's cohort lock (another cohort
    writing there is refused) and clears what an earlier, killed cohort left staged.
    """

    def __init__(self, root: Path, protocol_name: str, configuration: dict, command: str):
        self.root, self.protocol_name, self.command = Path(root), protocol_name, command
        self.configuration, self.hash = configuration, configuration_hash(configuration)
        self._lock_fd, self._new_lock = None, False
        self.record = {}

    def check(self, groups: dict[str, int], runs_each: int, overwrite: bool = False) -> None:
        """Every refusal a cohort of ``groups`` (participant -> counterbalancing group) into
        this root can meet, decided before anything is created: the places of the cohort's
        lock, staging folder and record, the record itself, the runs there (:meth:`pending`)
        and the dataset's files.

        Raises
        ------
        InputError
            One line naming the file and what is wrong; nothing is created or changed.
        """
        for name, kind in ((LOCK, "file"), (STAGING, "folder"), ("code", "folder"), (str(RECORD), "file")):
            _require_place(self.root / name, kind)
        self.record = self._read_record()
        self.pending(list(groups), runs_each, overwrite)
        for participant, group in groups.items():
            check_dataset(self.root, participant, group)

    def __enter__(self) -> "CohortRoot":
        _require_place(self.root / LOCK, "file")
        self._new_lock = not (self.root / LOCK).exists()
        self._lock_fd = os.open(self.root / LOCK, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o666)
        try:
            fcntl.flock(self._lock_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self._lock_fd)
            raise InputError(f"--out {self.root}: another driverloop cohort is writing into it; wait for it to "
                             "end, or choose another folder") from None
        try:
            _require_place(self.root / STAGING, "folder")
            shutil.rmtree(self.root / STAGING, ignore_errors=True)
            self.record = self._read_record()
        except BaseException as exc:
            self.__exit__(type(exc))
            raise
        return self

    def _read_record(self) -> dict:
        """The cohort record, checked whole ({} if there is none)."""
        path = self.root / RECORD
        record = read_json_object(path, "cohort record", AFRESH, MAX_RECORD_BYTES, strict=True) or {}
        problem = _record_problem(record)
        if problem:
            raise InputError(f"{path}: not a driverloop cohort record ({problem}); {AFRESH}")
        return record

    def __exit__(self, kind, *_) -> None:
        shutil.rmtree(self.root / STAGING, ignore_errors=True)
        if kind is InputError and self._new_lock and not self.record.get("participants"):
            (self.root / LOCK).unlink(missing_ok=True)  # a refused cohort leaves the root as it found it
        os.close(self._lock_fd)

    # -- what to run -------------------------------------------------------------------
    def pending(self, participants: list[str], runs_each: int, overwrite: bool = False) -> list[str]:
        """The participants to run: all but those whose ``runs_each`` runs are whole and
        recorded with this configuration.

        Raises
        ------
        InputError
            One line, before anything is run: the root holds runs of another protocol; or,
            without ``overwrite``, a participant there that no cohort recorded, or one
            recorded with another configuration (naming the first setting that differs).
        """
        recorded = self._recorded_hashes()
        statuses = {}  # each participant's folder name -> its runs' statuses
        for run in find_runs(self.root):
            sidecar = read_sidecar(run.sidecar) if run.has(SIDECAR) else {}
            if sidecar.get("protocol") != self.protocol_name:
                where = run.sidecar.relative_to(self.root)
                raise InputError(f"--out {self.root}: holds runs of another protocol ({where}: protocol "
                                 f"{short(sidecar.get('protocol'))}, this cohort's is {self.protocol_name}); "
                                 "choose another folder")
            statuses.setdefault(run.prefix.relative_to(self.root).parts[0], []).append(sidecar.get("status"))
        asked = set(participants)
        for folder in sorted(self.root.glob("sub-*")):
            label = folder.name[len("sub-"):]
            if label not in recorded and not (overwrite and label in asked):
                raise InputError(f"--out {self.root}: {folder.name} was not recorded by driverloop cohort "
                                 + ("(pass --overwrite to rerun it as this cohort's)" if label in asked else
                                    "; choose another folder"))
        for label, was in sorted(recorded.items()):
            if was != self.hash and not overwrite:
                raise InputError(f"--out {self.root}: sub-{label} was {self._difference(was)}; pass --overwrite to "
                                 "rerun this cohort's participants, or choose another folder")
        whole = lambda p: statuses.get(f"sub-{p}", []) == ["complete"] * runs_each
        return [p for p in participants if overwrite or recorded.get(p) != self.hash or not whole(p)]

    def other_configurations(self, participants: list[str]) -> list[str]:
        """The participants in the root, not among ``participants``, that another configuration
        recorded (kept by a rerun with ``--overwrite`` of only some)."""
        return sorted(p for p, was in self._recorded_hashes().items() if was != self.hash and p not in participants)

    def _recorded_hashes(self) -> dict:
        return self.record.get("participants", {})

    def _difference(self, was: str) -> str:
        before = self.record.get("configurations", {}).get(was)
        if not isinstance(before, dict):
            return "recorded with another configuration"
        differing = first_difference(before, self.configuration)
        if differing is None:
            return "recorded with another configuration"
        key, old, new = differing
        return f"recorded with {key}={short(old)}, this cohort has {key}={short(new)}"

    # -- writing -----------------------------------------------------------------------
    def begin(self) -> None:
        """Record the command and the configuration (the participants' hashes are kept)."""
        self.record = {"GeneratedBy": {"Name": "driverloop cohort", "Version": software_version()},
                       "command": self.command, "configuration": self.configuration,
                       "configuration_hash": self.hash,
                       "participants": dict(self._recorded_hashes()),
                       "configurations": {**self.record.get("configurations", {}), self.hash: self.configuration}}
        self._write_record()

    def put(self, participant: str, group: int, files, worker_root: str) -> None:
        """Put a participant's files (``(path relative to the root, bytes)`` pairs) in place whole.

        The fitted profile's sources, which name the worker's private root, are renamed
        onto this root. The participant is listed in the record before their folder is
        renamed into place, and in ``participants.tsv`` and the phenotype tables after.
        """
        staged = self.root / STAGING / participant
        top = f"sub-{participant}"
        for relative, data in files:
            parts = Path(relative).parts
            if not parts or parts[0] != top or ".." in parts or Path(relative).is_absolute():
                raise InputError(f"a worker returned {relative!r} for participant {participant}; expected a file "
                                 f"below {top}/")
            path = staged / relative
            path.parent.mkdir(parents=True, exist_ok=True)
            if path.name.endswith(".json") and "_profile" in path.name:  # written as save_profile writes it
                write_json_atomically(path, _rooted(data, worker_root, self.root), indent=2, allow_nan=False)
            else:
                path.write_bytes(data)
        self.record["participants"] = dict(sorted({**self.record["participants"], participant: self.hash}.items()))
        self._write_record()
        target, old = self.root / top, self.root / STAGING / f"replaced-{top}"
        if target.exists():
            target.rename(old)
        (staged / top).rename(target)
        shutil.rmtree(old, ignore_errors=True)
        record_participant(self.root, participant, group, software_version())
        restore_phenotype(self.root, participant)  # their questionnaires' rows, from their runs' answers

    def list_kept(self, participant: str, group: int) -> None:
        """List a kept participant in ``participants.tsv`` (in case a killed cohort had not)."""
        record_participant(self.root, participant, group, software_version())

    def _write_record(self) -> None:
        (self.root / RECORD).parent.mkdir(exist_ok=True)
        write_json_atomically(self.root / RECORD, self.record, indent=1, allow_nan=False)


def _require_place(path: Path, kind: str) -> None:
    check_place(path, kind, f"the cohort's {kind}", AFRESH)


def _record_problem(record: dict) -> str | None:
    """What is wrong with a cohort record's shape (None if nothing): its participants map labels
    to hashes, its configurations map each hash to the configuration it is the hash of, and
    every number in it is finite."""
    participants, configurations = record.get("participants", {}), record.get("configurations", {})
    if not isinstance(participants, dict) or not all(
            isinstance(k, str) and LABEL.fullmatch(k) and isinstance(v, str) and HASH.fullmatch(v)
            for k, v in participants.items()):
        return "'participants': expected an object of participant labels and configuration hashes"
    if not isinstance(configurations, dict) or not all(isinstance(v, dict) for v in configurations.values()):
        return "'configurations': expected an object of configuration hashes and configurations"
    if not all(_finite(v) for v in record.values()):
        return "a number that is not finite"
    changed = next((k for k, v in configurations.items() if configuration_hash(v) != k), None)
    if changed is not None:
        return f"'configurations': the configuration under {short(changed)} is not the one it is the hash of"
    for key in ("configuration", "configuration_hash"):
        if key in record and not isinstance(record[key], dict if key == "configuration" else str):
            return f"'{key}': expected {'an object' if key == 'configuration' else 'a hash'}"
    return None


def _finite(value) -> bool:
    """Every number within ``value`` (nested lists and objects) is finite."""
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    if isinstance(value, list):
        return all(_finite(v) for v in value)
    return not isinstance(value, float) or math.isfinite(value)


def _rooted(data: bytes, worker_root: str, root: Path) -> dict:
    """A fitted profile with the paths of its ``sources`` moved from ``worker_root`` onto ``root``."""
    profile = json.loads(data)
    prefix = worker_root.rstrip("/") + "/"
    profile["sources"] = [str(root.resolve() / s[len(prefix):]) if isinstance(s, str) and s.startswith(prefix) else s
                          for s in profile.get("sources", [])]
    return profile
