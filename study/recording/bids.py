"""The BIDS naming of a recordings root, declared once for writer and reader (docs/recording.md §2).

A run's files are ``sub-<label>/ses-<n>/beh/sub-<label>_ses-<n>_task-ecodrive_run-<r>_<suffix>``
(:class:`RunName` builds and parses them); recordings made before driverloop used the
``beh/`` datatype folder have them in ``ses-<n>/`` itself. :func:`find_runs` is the one
walk of a recordings root: ``recover``, the next run number, ``analyze``, ``fit`` and
the error logs all find runs through it.
"""

import os
import re
from dataclasses import dataclass
from pathlib import Path

from study.errors import InputError

TASK = "ecodrive"
DATATYPE = "beh"
"""The BIDS datatype folder of a session's runs (behavioural data)."""
LABEL = re.compile(r"[A-Za-z0-9]{1,64}")
"""A BIDS label: ASCII letters and digits only, here at most 64 of them."""
MAX_SESSION = 999
"""The highest session number."""
MAX_NUMBER_DIGITS = 9
"""A session or run number in a file name has at most this many digits (no 64-bit overflow)."""
SIDECAR, STEP_LOG, FRAMES, EVENTS = "beh.json", "beh.tsv", "frames.tsv", "events.tsv"
"""The suffixes of a run's four files: its sidecar, step log, frame log and events."""
ANSWERS = "answers.tsv"
"""The suffix of the answers to the questionnaires asked after a run, if any were (docs/recording.md §8)."""
RUN_SUFFIXES = (SIDECAR, STEP_LOG, FRAMES, EVENTS, ANSWERS)
_NUMBER = rf"[0-9]{{1,{MAX_NUMBER_DIGITS}}}"
_RUN_FILE = re.compile(rf"sub-(?P<participant>[A-Za-z0-9]{{1,64}})_ses-(?P<session>{_NUMBER})"
                       rf"_task-(?P<task>[A-Za-z0-9]{{1,64}})_run-(?P<run>{_NUMBER})"
                       rf"_(?P<suffix>{'|'.join(re.escape(s) for s in RUN_SUFFIXES)})")
RUN_FILE_FORM = "sub-<label>_ses-<number>_task-<name>_run-<number>_beh.json"
"""A run's sidecar's name, as messages show it."""


@dataclass(frozen=True, order=True)
class RunName:
    """The entities that name one run (one block of a session), like MNE-BIDS's ``BIDSPath``.

    Parameters
    ----------
    participant : str
        The BIDS label, without ``sub-``.
    session, run : int
    task : str
    """

    participant: str
    session: int
    run: int
    task: str = TASK

    @property
    def stem(self) -> str:
        """``sub-<label>_ses-<n>_task-<task>_run-<r>``: every file of the run starts with it."""
        return f"sub-{self.participant}_ses-{self.session}_task-{self.task}_run-{self.run}"

    def file(self, suffix: str) -> str:
        """The name of the run's file with ``suffix`` (one of :data:`RUN_SUFFIXES`)."""
        return f"{self.stem}_{suffix}"

    @classmethod
    def parse(cls, file_name: str) -> tuple["RunName", str] | None:
        """The run and the suffix a file name gives, None if it is no run's file."""
        match = _RUN_FILE.fullmatch(file_name)
        if match is None:
            return None
        return cls(match["participant"], int(match["session"]), int(match["run"]), match["task"]), match["suffix"]


def participant_label(participant: str) -> str:
    """``participant`` if it is a BIDS label (``sub-<label>`` names a folder), else InputError.

    A label is ASCII letters and digits only (BIDS), here at most 64: no separators, dots,
    spaces or control characters can reach a path, and no other script's digits can be
    read as the participant's number.
    """
    if not LABEL.fullmatch(participant):
        shown = participant if len(participant) <= 40 else participant[:40] + "..."
        raise InputError(f"--participant {shown!r}: expected a BIDS label of 1 to 64 ASCII letters and digits "
                         "with a number, e.g. P07")
    return participant


def session_label(session: int) -> int:
    """``session`` if it is a session number from 1 to :data:`MAX_SESSION`, else InputError."""
    if not 1 <= session <= MAX_SESSION:
        raise InputError(f"--session: expected an integer from 1 to {MAX_SESSION}, got {str(session)[:40]}")
    return session


def session_folder(root: Path, participant: str, session: int) -> Path:
    """A session's folder ``sub-<id>/ses-<n>`` under ``root`` (its runs are in :func:`run_folder`)."""
    return Path(root) / f"sub-{participant}" / f"ses-{session}"


def run_folder(root: Path, participant: str, session: int) -> Path:
    """The folder a session's new runs are recorded in: ``sub-<id>/ses-<n>/beh``."""
    return session_folder(root, participant, session) / DATATYPE


def check_run_folder(root: Path, participant: str, session: int) -> Path:
    """The run folder of a session (:func:`run_folder`), if every part of it that exists is a folder.

    Checked before anything of a session is written: a file where ``sub-<id>``,
    ``ses-<n>`` or ``beh`` should be would otherwise fail the first run, after the
    dataset's files had been written.

    Raises
    ------
    InputError
        Naming the first part that is not a folder.
    """
    folder = run_folder(root, participant, session)
    for part in (Path(root), folder.parent.parent, folder.parent, folder):
        if (part.exists() or part.is_symlink()) and not part.is_dir():
            raise InputError(f"{part}: a file is in the way (expected a folder, for the runs in {folder}); "
                             "nothing was recorded")
    return folder


def enclosing_participant_folder(root: Path) -> Path | None:
    """The participant folder (``sub-<label>``) of a dataset that ``root`` lies in, or is
    (None if none): a recordings root there would put a dataset inside another's
    participant, which the outer dataset's validator rejects. A folder is a dataset's
    when the folder above it holds a ``dataset_description.json`` or ``participants.tsv``."""
    resolved = Path(root).resolve()
    for folder in (resolved, *resolved.parents):
        if folder.name.startswith("sub-") and any(
                (folder.parent / name).exists() for name in ("dataset_description.json", "participants.tsv")):
            return folder
    return None


def profile_stem(participant: str, session: int) -> str:
    """``sub-<id>_ses-<n>_profile``: the session's fitted profiles are ``<stem>.json``, ``<stem>-2.json`` ..."""
    return f"sub-{participant}_ses-{session}_profile"


@dataclass(frozen=True, order=True)
class FoundRun:
    """A run :func:`find_runs` found: its folder and file stem, and its entities.

    Parameters
    ----------
    prefix : Path
        The folder and the stem, ``.../sub-P01_ses-1_task-ecodrive_run-3``.
    name : RunName or None
        None when the file only looks like a run's (``_task-`` and ``_run-`` before
        ``_beh.json`` or ``_beh.tsv``) but its name does not parse: a reader refuses it.
    """

    prefix: Path
    name: RunName | None

    def path(self, suffix: str) -> Path:
        """The run's file with ``suffix`` (it may not exist)."""
        return Path(f"{self.prefix}_{suffix}")

    @property
    def sidecar(self) -> Path:
        return self.path(SIDECAR)

    @property
    def step_log(self) -> Path:
        return self.path(STEP_LOG)

    def has(self, suffix: str) -> bool:
        """Whether the file with ``suffix`` is there (a dangling symlink counts: a reader refuses it)."""
        path = self.path(suffix)
        return path.exists() or path.is_symlink()


def run_of(sidecar: Path) -> FoundRun:
    """The run whose sidecar is ``sidecar`` (its other files are named from it)."""
    sidecar = Path(sidecar)
    parsed = RunName.parse(sidecar.name)
    return FoundRun(sidecar.with_name(sidecar.name[: -len(SIDECAR) - 1]), parsed[0] if parsed else None)


def find_runs(path: Path) -> list[FoundRun]:
    """Every run at or below ``path``, sorted by folder and name; the one walk of a root.

    ``path`` may be a recordings root (its ``sub-*/ses-*`` folders are searched), a
    participant's ``sub-*`` folder, a session's ``ses-*`` folder, or any other folder
    (searched whole: a ``beh/`` folder, a folder above several roots). Below a session
    folder runs are found at any depth, so the older layout without ``beh/`` is read
    too; symlinked folders are not followed. A run is found by its sidecar or by its
    step log, so a step log whose sidecar is missing is found as well: the reader
    decides what that means.

    Raises
    ------
    InputError
        A folder searched cannot be read (its runs would be missed).
    """
    runs = {}
    for folder in _searched(Path(path)):
        for parent, subfolders, files in os.walk(folder, onerror=_unreadable):
            subfolders.sort()
            for name in set(files) | set(subfolders):  # a sidecar that is a folder is refused when read
                for suffix in (SIDECAR, STEP_LOG):
                    if name.endswith("_" + suffix) and "_task-" in name and "_run-" in name:
                        parsed = RunName.parse(name)
                        prefix = Path(parent) / name[: -len(suffix) - 1]
                        runs[prefix] = FoundRun(prefix, parsed[0] if parsed else None)
    return sorted(runs.values(), key=lambda r: str(r.prefix))


def _searched(path: Path) -> list[Path]:
    """The folders :func:`find_runs` walks for ``path``."""
    if not path.is_dir():
        return []
    if re.fullmatch(r"ses-.+", path.name):
        return [path]
    if re.fullmatch(r"sub-.+", path.name):
        return sorted(p for p in path.glob("ses-*") if p.is_dir())
    sessions = sorted(p for p in path.glob("sub-*/ses-*") if p.is_dir())
    return sessions if sessions or any(p.is_dir() for p in path.glob("sub-*")) else [path]


def _unreadable(exc: OSError) -> None:
    raise InputError(f"{exc.filename}: cannot be read ({exc.strerror or exc}); its runs would be missed")
