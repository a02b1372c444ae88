"""Crash-safe recording of lab sessions in a BIDS-style folder (docs/design.md §4).

A session's runs are in its BIDS datatype folder ``sub-<id>/ses-<n>/beh/``
(:func:`run_folder`), one run per block, ``sub-<id>_ses-<n>_task-ecodrive_run-<r>_*``:

* ``_beh.tsv``: one row per control step (:data:`BEH_COLUMNS`);
* ``_frames.tsv``: one row per frame (pedals, speed, frame time);
* ``_events.tsv``: ``onset``, ``duration``, ``trial_type``, ``detail``;
* ``_beh.json``: the sidecar (participant, session, condition, group, seed, device,
  advice mode, profile before and after, the learner's response model, bins and gate
  switches, dropped frames, late solves, status).

What the step log's and the events' columns mean (:data:`BEH_COLUMN_DESCRIPTIONS`,
:data:`EVENT_COLUMN_DESCRIPTIONS`) is written once at the root, as the dataset's data
dictionaries ``task-ecodrive_beh.json`` and ``task-ecodrive_events.json``
(:mod:`study.lab.dataset`); being named like sidecars, they are told from runs by the
``_run-<r>`` in a run's name (:data:`RUN_PATTERN`).

Recordings made before driverloop used the datatype folder have their runs in
``sub-<id>/ses-<n>/`` itself; they are read wherever runs are read (:func:`recover`,
:func:`next_run_number` and the analysis look below a session folder at any depth), and
a new run of such a session takes the next run number after them.

Rows are flushed as they are written and fsynced at least every second, so a crash
loses at most the last second; files are created exclusively, so nothing is ever
overwritten: a new run takes the next run number.

A run is *live* while its recorder holds an exclusive advisory lock (``flock``) on the
run's ``_beh.tsv``, from before its sidecar first says ``running`` until after it says
``complete`` or ``aborted``. The operating system drops the lock when the process ends,
however it ends (even on SIGKILL), so a run whose sidecar says ``running`` but whose
lock is free was interrupted: :func:`recover` closes it as ``aborted``, and leaves a
live run alone (:func:`probe_run` tells the two apart, for it and for the analysis).
The sidecar names the recording process (``recorder_pid``,
``recorder_host``) so that a skipped run can be traced to it.
"""

import errno
import fcntl
import json
import os
import re
import socket
import stat
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from sim.files import write_json_atomically
from study.errors import InputError

BEH_COLUMNS = (
    "onset_s", "block", "condition", "step", "position_m", "speed_mps", "advised_control_mps2",
    "applied_control_mps2", "error_mps2", "error_bin", "target_speed_mps", "fuel_ml", "advised_speed_mps",
    "next_light", "light_phase", "light_countdown_s", "gap_m", "solve_ms", "late_solve",
    "advised_band_low_mps", "advised_band_high_mps", "preview_s", "cue", "residual_mps2", "saturated",
    "driver_model",
)
"""The step log's columns. ``advised_speed_mps`` is the marker the HUD showed at the step's
start (the followable preview ``preview_s`` ahead, or the legacy speed after one step,
Eq. 1), ``advised_band_*`` its band (n/a for legacy advice) and ``cue`` the cue of the
step's first frame. ``error_mps2`` is u^f - u against the step's advice u(k);
``residual_mps2`` the residual against the driver's identified response (the error for
legacy advice) and ``error_bin`` its bin in the learner's bins then in use; ``saturated``
whether it lies outside them; ``driver_model`` the model (``population`` or ``personal``)
the learner's gate had chosen when the step began (docs/design.md §11.2-§11.5)."""
BEH_COLUMN_DESCRIPTIONS = {
    "onset_s": {"Description": "time of the step's start since the block's start", "Units": "s"},
    "block": {"Description": "the protocol's block (one run per block)"},
    "condition": {"Description": "the block's advice condition",
                  "Levels": {"none": "no advice", "passive": "advice that ignores the driver's errors",
                             "personalised": "SMPC with the participant's chain, learnt during the session",
                             "paper-smpc": "SMPC with the paper's chain"}},
    "step": {"Description": "control step, from 0"},
    "position_m": {"Description": "the car's position along the road at the step's start", "Units": "m"},
    "speed_mps": {"Description": "the car's speed at the step's start", "Units": "m/s"},
    "advised_control_mps2": {"Description": "the advised control u(k) (n/a without advice)", "Units": "m/s^2"},
    "applied_control_mps2": {"Description": "the participant's mean applied control u^f over the step",
                             "Units": "m/s^2"},
    "error_mps2": {"Description": "applied minus advised control, u^f - u(k)", "Units": "m/s^2"},
    "error_bin": {"Description": "bin of the residual in the learner's bins then in use (from 0)"},
    "target_speed_mps": {"Description": "the speed that reaches the next light in a green window",
                         "Units": "m/s"},
    "fuel_ml": {"Description": "fuel used during the step", "Units": "mL"},
    "advised_speed_mps": {"Description": "the advised speed the HUD showed at the step's start", "Units": "m/s"},
    "next_light": {"Description": "number of the next traffic light, from 1 (0: none ahead)"},
    "light_phase": {"Description": "the next light's phase at the step's start",
                    "Levels": {"red": "red", "green": "green", "none": "no light ahead"}},
    "light_countdown_s": {"Description": "time until the next light changes phase", "Units": "s"},
    "gap_m": {"Description": "gap to the car ahead (n/a without one)", "Units": "m"},
    "solve_ms": {"Description": "time the planner took for the step's advice (n/a if late)", "Units": "ms"},
    "late_solve": {"Description": "whether the advice came late and the shifted previous plan was used",
                   "Levels": {"0": "on time", "1": "late"}},
    "advised_band_low_mps": {"Description": "lower edge of the advised speed's band (n/a for legacy advice)",
                             "Units": "m/s"},
    "advised_band_high_mps": {"Description": "upper edge of the advised speed's band (n/a for legacy advice)",
                              "Units": "m/s"},
    "preview_s": {"Description": "how far ahead the advised speed looks (n/a for legacy advice)", "Units": "s"},
    "cue": {"Description": "the HUD's cue at the step's first frame (n/a without advice)",
            "Levels": {"accelerate": "accelerate", "hold": "hold the speed", "ease off": "ease off"}},
    "residual_mps2": {"Description": "applied control against the driver's identified response "
                                     "(the error for legacy advice)", "Units": "m/s^2"},
    "saturated": {"Description": "whether the residual lies outside the learner's bins",
                  "Levels": {"0": "inside", "1": "outside"}},
    "driver_model": {"Description": "the model the learner's gate had chosen when the step began",
                     "Levels": {"population": "the population's model", "personal": "the participant's own"}},
}
"""The step log's column descriptions (its BIDS data dictionary, ``task-ecodrive_beh.json``
at the root, :mod:`study.lab.dataset`)."""
FRAME_COLUMNS = ("onset_s", "frame", "throttle", "brake", "applied_control_mps2", "speed_mps", "position_m",
                 "frame_ms", "paused")
EVENT_COLUMNS = ("onset", "duration", "trial_type", "detail")
EVENT_COLUMN_DESCRIPTIONS = {
    "onset": {"Description": "time of the event since the block's start", "Units": "s"},
    "duration": {"Description": "duration of the event (0: an instant)", "Units": "s"},
    "trial_type": {"Description": "what happened", "Levels": {
        "block_start": "the block started", "block_end": "the block ended (detail: its status)",
        "pause": "the participant paused", "resume": "the participant resumed",
        "device_lost": "the pedals' controller was disconnected", "device_returned": "it was reconnected",
        "late_solve": "the step's advice came late", "red_violation": "the car crossed a red light",
        "personal_model": "the learner's gate switched model", "quit": "the block was ended early",
        "aborted": "the run was closed by driverloop recover after a crash"}},
    "detail": {"Description": "what the event concerns, in words"},
}
"""The events' column descriptions (``task-ecodrive_events.json`` at the root)."""
TASK = "ecodrive"
DATATYPE = "beh"
"""The BIDS datatype folder of a session's runs (behavioural data)."""
SYNC_EVERY_S = 0.5
RUN_PATTERN = re.compile(r"_run-(\d+)_beh\.json$")
MAX_SIDECAR_BYTES = 16 * 2**20
"""The largest sidecar read (16 MiB; driverloop writes a few kilobytes)."""
RUN_FILE_PATTERN = re.compile(r"(_run-\d+)_(beh|frames|events)\.(tsv|json)$")
"""The end of a run's file name (a root's data dictionary ``task-ecodrive_beh.json`` is no run's)."""


def session_folder(root: Path, participant: str, session: int) -> Path:
    """A session's folder ``sub-<id>/ses-<n>`` under ``root`` (its runs are in :func:`run_folder`)."""
    return Path(root) / f"sub-{participant}" / f"ses-{session}"


def run_folder(root: Path, participant: str, session: int) -> Path:
    """The folder a session's new runs are recorded in: ``sub-<id>/ses-<n>/beh``."""
    return session_folder(root, participant, session) / DATATYPE


def next_run_number(folder: Path) -> int:
    """One more than the highest run recorded in ``folder`` or below it (runs are never
    overwritten): given the session folder, runs of the older layout beside ``beh/`` count."""
    runs = [int(m.group(1)) for p in Path(folder).rglob("*_beh.json") if (m := RUN_PATTERN.search(p.name))]
    return max(runs, default=0) + 1


def write_sidecar(path: Path, document: dict) -> None:
    """A sidecar, atomically, in strict JSON (BIDS readers reject NaN)."""
    write_json_atomically(path, document, indent=2, allow_nan=False)


class RunRecorder:
    """Writes one run (block) of a session.

    Parameters
    ----------
    folder : Path
        The session's run folder ``sub-<id>/ses-<n>/beh`` (:func:`run_folder`); created if missing.
    participant : str
    session, run : int
    sidecar : dict
        What the sidecar records besides status and counts (condition, seed, device ...).
    """

    def __init__(self, folder: Path, participant: str, session: int, run: int, sidecar: dict):
        folder.mkdir(parents=True, exist_ok=True)
        self.prefix = folder / f"sub-{participant}_ses-{session}_task-{TASK}_run-{run}"
        self.sidecar_path = Path(f"{self.prefix}_beh.json")
        if self.sidecar_path.exists():
            raise FileExistsError(f"{self.sidecar_path} exists: a run is never overwritten")
        self._files = {}
        for kind, columns in (("beh", BEH_COLUMNS), ("frames", FRAME_COLUMNS), ("events", EVENT_COLUMNS)):
            handle = open(f"{self.prefix}_{kind}.tsv", "x", encoding="utf-8")  # exclusive: never overwrite
            handle.write("\t".join(columns) + "\n")
            self._files[kind] = (handle, columns)
        # held until close(), and by the OS only as long as this process lives: recover() reads it as "live"
        fcntl.flock(self._files["beh"][0].fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        self.sidecar = {"participant": participant, "session": session, "run": run, "status": "running",
                        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "recorder_pid": os.getpid(),
                        "recorder_host": socket.gethostname(), **sidecar}
        write_sidecar(self.sidecar_path, self.sidecar)
        self._last_sync = time.monotonic()
        self.rows = 0

    def beh(self, row: dict) -> None:
        self._write("beh", row)
        self.rows += 1

    def frame(self, row: dict) -> None:
        self._write("frames", row)

    def event(self, onset: float, trial_type: str, detail: str = "", duration: float = 0.0) -> None:
        self._write("events", {"onset": onset, "duration": duration, "trial_type": trial_type, "detail": detail})

    def _write(self, kind: str, row: dict) -> None:
        handle, columns = self._files[kind]
        handle.write("\t".join(_cell(row.get(c)) for c in columns) + "\n")
        handle.flush()
        now = time.monotonic()
        if now - self._last_sync >= SYNC_EVERY_S:
            self.sync()
            self._last_sync = now

    def sync(self) -> None:
        for handle, _ in self._files.values():
            handle.flush()
            os.fsync(handle.fileno())

    def update_sidecar(self, **fields) -> None:
        self.sidecar.update(fields)
        write_sidecar(self.sidecar_path, self.sidecar)

    def close(self, status: str = "complete", **fields) -> None:
        """Finish the run: sync everything and mark the sidecar ``complete`` (or ``aborted``).

        The sidecar is written before the files (and with them the run's lock) are
        released, so that no :func:`recover` ever sees a finished run as interrupted.
        """
        self.sync()
        try:
            self.update_sidecar(status=status, ended=time.strftime("%Y-%m-%dT%H:%M:%S%z"), beh_rows=self.rows,
                                **fields)
        finally:
            for handle, _ in self._files.values():
                handle.close()


def _cell(value) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return "n/a" if value != value else f"{value:.6g}"
    return str(value).replace("\t", " ").replace("\n", " ")


@dataclass(frozen=True)
class LiveRun:
    """A run that :func:`recover` left alone because its recorder still holds its lock."""

    sidecar: Path
    recorder_pid: int | None
    recorder_host: str | None

    def recorded_by(self) -> str:
        """``pid N``, with ``on HOST`` when another machine records it (``another process`` if unknown)."""
        by = "another process" if self.recorder_pid is None else f"pid {self.recorder_pid}"
        if self.recorder_host and self.recorder_host != socket.gethostname():
            by += f" on {self.recorder_host}"
        return by


@dataclass(frozen=True)
class Recovery:
    """What :func:`recover` did: the sidecars it closed as ``aborted``, and the live runs it skipped."""

    recovered: tuple[Path, ...]
    live: tuple[LiveRun, ...]


def recover(path: Path) -> Recovery:
    """Close every interrupted run under ``path`` (a run's file, a session folder or above).

    A trailing partial line of each TSV is dropped, an ``aborted`` event is added, and
    the sidecar is marked ``aborted`` with the number of rows kept. Runs already closed
    are left alone, and so are live runs, whose recorder still holds the run's lock:
    they are listed in :attr:`Recovery.live`, untouched.

    Parameters
    ----------
    path : Path
        A run's file, a session folder or any folder above it.

    Returns
    -------
    Recovery
        The sidecars changed, and the live runs skipped.

    Raises
    ------
    InputError
        ``path`` is a file but not a run's, a sidecar is missing or unreadable, or a
        table of a run to close is a folder or cannot be read and written (all
        sidecars and tables are checked before any run is changed).
    """
    path = Path(path)
    if path.is_file():
        if not RUN_FILE_PATTERN.search(path.name):
            raise InputError(f"{path}: not a run's file (expected ..._run-N_beh.tsv, _frames.tsv, _events.tsv "
                             "or _beh.json), nor a folder")
        sidecars = [Path(RUN_FILE_PATTERN.sub(r"\1_beh.json", str(path)))]
    else:
        sidecars = sorted(p for p in path.rglob("*_beh.json") if RUN_PATTERN.search(p.name))
    running = [p for p in sidecars if _read_sidecar(p).get("status") == "running"]  # all read before any change
    for sidecar_path in running:  # and every file of each run to close checked, before any is changed
        _check_run_tables(str(sidecar_path)[: -len("_beh.json")])
    recovered, live = [], []
    for sidecar_path in running:
        with probe_run(sidecar_path, exclusive=True) as (state, sidecar):
            if state == "live":
                live.append(LiveRun(sidecar_path, sidecar.get("recorder_pid"), sidecar.get("recorder_host")))
            elif state == "interrupted":
                _close_interrupted(str(sidecar_path)[: -len("_beh.json")], sidecar_path, sidecar)
                recovered.append(sidecar_path)
    return Recovery(tuple(recovered), tuple(live))


@contextmanager
def probe_run(sidecar_path: Path, exclusive: bool, max_bytes: int | None = MAX_SIDECAR_BYTES):
    """Whether the run of ``sidecar_path`` is live, and its sidecar, read under the run's lock.

    The run's ``_beh.tsv`` is locked without waiting (``flock``, exclusively or shared):
    if its recorder holds it, the run is ``live``; else the lock is held until the block
    ends, and the sidecar, read again under it (the run may have closed since it was
    last read), says whether it is ``interrupted`` (still ``running``) or ``closed``. A
    run without its ``_beh.tsv`` (a crash before it was written) is probed unlocked.

    Parameters
    ----------
    sidecar_path : Path
        The run's ``_beh.json``.
    exclusive : bool
        An exclusive lock (to change the run: :func:`recover`) or a shared one (to read it).
    max_bytes : int, optional
        The largest sidecar read (:data:`MAX_SIDECAR_BYTES`; no bound if None).

    Yields
    ------
    tuple of (str, dict)
        The state, ``live``, ``interrupted`` or ``closed``, and the sidecar. A live run
        whose sidecar already says it has ended is ``closed`` (its recorder writes the
        sidecar last, after syncing every table).

    Raises
    ------
    InputError
        The step log is there but cannot be opened, or the sidecar does not read.
    """
    beh_path = Path(str(sidecar_path)[: -len("_beh.json")] + "_beh.tsv")
    try:
        lock = open(beh_path, "rb")
    except FileNotFoundError:
        lock = None
    except OSError as exc:
        raise InputError(f"{beh_path}: the run's step log cannot be read ({exc.strerror or exc})") from None
    try:
        blocked = False
        if lock is not None:
            try:
                fcntl.flock(lock.fileno(), (fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH) | fcntl.LOCK_NB)
            except BlockingIOError:
                blocked = True
        sidecar = _read_sidecar(sidecar_path, max_bytes)
        running = sidecar.get("status") == "running"
        yield ("closed" if not running else "live" if blocked else "interrupted"), sidecar
    finally:
        if lock is not None:
            lock.close()


def read_text(path: Path, what: str, consequence: str, max_bytes: int | None = None,
              encoding: str = "utf-8") -> str | None:
    """``path``'s text, None if there is no such file.

    Only a regular file is read: a device or a pipe, which would never end or would
    wait for a writer for ever, is refused before it is opened (and again once opened,
    should it have been swapped in meanwhile).

    Parameters
    ----------
    path : Path
    what : str
        What the file is, in the messages (``sidecar``, ``participants table``).
    consequence : str
        What the refusal means, the messages' last words (``nothing was changed``).
    max_bytes : int, optional
        The largest file read; at most ``max_bytes + 1`` bytes are read (no bound if None).
    encoding : str
        ``utf-8``, or ``utf-8-sig`` to accept a byte-order mark.

    Raises
    ------
    InputError
        One line naming ``path``: not a regular file, larger than ``max_bytes``, not
        text in ``encoding``, or unreadable (a folder, no permission ...).
    """
    unreadable = f"{path}: not a readable {what}"
    try:
        mode = os.stat(path).st_mode
        if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):  # a folder: named as one below
            raise InputError(f"{unreadable} (not a regular file); {consequence}")
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with open(fd, "rb") as handle:
            mode = os.fstat(fd).st_mode
            if stat.S_ISDIR(mode):
                raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR))
            if not stat.S_ISREG(mode):
                raise InputError(f"{unreadable} (not a regular file); {consequence}")
            data = handle.read() if max_bytes is None else handle.read(max_bytes + 1)
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise InputError(f"{unreadable} ({exc.strerror or type(exc).__name__}); {consequence}") from None
    if max_bytes is not None and len(data) > max_bytes:
        raise InputError(f"{unreadable} (more than {max_bytes:,} bytes, the largest {what} read); {consequence}")
    try:
        return data.decode(encoding)
    except UnicodeDecodeError:
        raise InputError(f"{unreadable} (not UTF-8 text); {consequence}") from None


def read_json_object(path: Path, what: str = "sidecar", consequence: str = "nothing was changed",
                     max_bytes: int | None = None, strict: bool = False, encoding: str = "utf-8") -> dict | None:
    """The JSON object in ``path`` (a sidecar, a dataset file), None if there is no such file.

    Read by :func:`read_text` (regular files only, at most ``max_bytes``).

    Parameters
    ----------
    path : Path
    what, consequence, max_bytes, encoding
        As for :func:`read_text`.
    strict : bool
        Refuse ``NaN`` and ``Infinity``, which Python's ``json`` reads but strict JSON
        readers (BIDS's among them) do not.

    Raises
    ------
    InputError
        One line naming ``path``: unreadable (see :func:`read_text`), not JSON (or not
        strict JSON), nested too deep, a number with too many digits, or not an object.
    """
    text = read_text(path, what, consequence, max_bytes, encoding)
    if text is None:
        return None
    try:
        document = json.loads(text, parse_constant=_no_constant if strict else None)
    except _NotStrictJson as exc:
        raise InputError(f"{path}: not a readable {what} (not JSON: {exc} is not a JSON number); "
                         f"{consequence}") from None
    except RecursionError:
        raise InputError(f"{path}: not a {what} (lists or objects nested too deep); {consequence}") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not a readable {what} (not JSON: {exc}); {consequence}") from None
    except ValueError:  # an integer over Python's integer-string conversion limit
        raise InputError(f"{path}: not a readable {what} (a number with more than {sys.get_int_max_str_digits()} "
                         f"digits); {consequence}") from None
    if not isinstance(document, dict):
        raise InputError(f"{path}: not a {what} (expected a JSON object); {consequence}")
    return document


class _NotStrictJson(Exception):
    """NaN or Infinity in a file: Python's json reads them, BIDS readers (and a strict rewrite) do not."""


def _no_constant(name: str):
    raise _NotStrictJson(name)


def _read_sidecar(path: Path, max_bytes: int | None = MAX_SIDECAR_BYTES) -> dict:
    """A run's sidecar (:func:`read_json_object`); :class:`InputError` naming it if it is
    missing, not a regular file (a device or a pipe, which would never end), larger than
    ``max_bytes`` or not a JSON object."""
    document = read_json_object(path, "sidecar", "nothing was changed", max_bytes)
    if document is None:
        raise InputError(f"{path}: the run's sidecar is missing")
    return document


def _check_run_tables(prefix: str) -> None:
    """:class:`InputError` naming a run's TSV that is there but is not a file this user can read and write."""
    for kind in ("beh", "frames", "events"):
        path = Path(f"{prefix}_{kind}.tsv")
        if not (path.exists() or path.is_symlink()):
            continue  # a table the crash left unwritten: recovery creates it empty
        if not path.is_file():
            raise InputError(f"{path}: not a run's table (expected a file, found "
                             f"{'a folder' if path.is_dir() else 'something else'}); nothing was changed")
        if not os.access(path, os.R_OK | os.W_OK):
            raise InputError(f"{path}: the run's table cannot be read and written by this user; nothing was changed")


def _close_interrupted(prefix: str, sidecar_path: Path, sidecar: dict) -> None:
    kept = {kind: _drop_partial_line(Path(f"{prefix}_{kind}.tsv")) for kind in ("beh", "frames", "events")}
    last_onset = _last_onset(Path(f"{prefix}_beh.tsv"))
    # BIDS requires an event's onset to be a number: the last frame's if no step was logged, else 0
    onset = last_onset if last_onset is not None else _last_onset(Path(f"{prefix}_frames.tsv"))
    onset = 0.0 if onset is None else onset
    with open(f"{prefix}_events.tsv", "a", encoding="utf-8") as handle:
        handle.write("\t".join((_cell(onset), "0", "aborted", "run recovered after a crash")) + "\n")
    sidecar.update(status="aborted", recovered=time.strftime("%Y-%m-%dT%H:%M:%S%z"), beh_rows=kept["beh"],
                   last_onset_s=last_onset)
    write_sidecar(sidecar_path, sidecar)


def _drop_partial_line(path: Path) -> int:
    """Truncate a TSV after its last complete line; returns the data rows kept."""
    if not path.exists():
        path.write_text("")
        return 0
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    if end < len(data):
        with open(path, "r+b") as handle:
            handle.truncate(end)
    return max(data[:end].count(b"\n") - 1, 0)


def _last_onset(path: Path) -> float | None:
    lines = path.read_text(encoding="utf-8").splitlines()
    if len(lines) < 2:
        return None
    try:
        return float(lines[-1].split("\t")[0])
    except ValueError:
        return None
