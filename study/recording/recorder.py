"""Crash-safe recording of one run of a lab session (docs/recording.md §4).

:class:`RunRecorder` writes one run, named by :class:`study.recording.bids.RunName` and
with the columns of :mod:`study.recording.columns`; :func:`next_run_number` numbers a new
run and :func:`cell` writes a value as a TSV cell. The files, the sidecar and how they
survive a crash (exclusive creation, :data:`SYNC_EVERY_S`, the step log's lock) are
specified in docs/recording.md §4. The fsyncs run on a thread of their own, so that a
slow disk never holds up the frame that wrote the row.
"""

import fcntl
import os
import socket
import threading
import time
import weakref
from pathlib import Path

from study.errors import InputError
from study.recording.bids import EVENTS, FRAMES, SIDECAR, STEP_LOG, RunName, find_runs
from study.recording.columns import BEH_COLUMNS, EVENT_COLUMNS, FRAME_COLUMNS
from study.recording.files import write_sidecar

SYNC_EVERY_S = 0.5
"""The longest a written row waits for an fsync (s)."""


def next_run_number(folder: Path) -> int:
    """One more than the highest run recorded in ``folder`` or below it (runs are never
    overwritten): given the session folder, runs of the older layout beside ``beh/`` count,
    and so does a step log whose sidecar is missing."""
    return max((run.name.run for run in find_runs(folder) if run.name is not None), default=0) + 1


MAX_RUN_ATTEMPTS = 1000
"""How many run numbers :func:`open_next_run` tries before it gives up."""


def open_next_run(folder: Path, session_folder: Path, participant: str, session: int, sidecar: dict) -> "RunRecorder":
    """A recorder of the session's next run: the next number free when its files are created.

    Sessions of one participant and session may record at once (two computers, a rerun
    started twice): each takes the lowest number after the session's runs whose files it
    can create exclusively, so the two get distinct runs and neither fails.

    Parameters
    ----------
    folder : Path
        The run folder (:func:`study.recording.bids.run_folder`).
    session_folder : Path
        The session's folder, whose runs (older layout included) the number follows.
    participant, session, sidecar
        As for :class:`RunRecorder`.
    """
    run = next_run_number(session_folder)
    for _ in range(MAX_RUN_ATTEMPTS):
        try:
            return RunRecorder(folder, participant, session, run, sidecar)
        except FileExistsError:
            run += 1
    raise InputError(f"{folder}: no free run number after {MAX_RUN_ATTEMPTS} tries; nothing was recorded")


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
        self.name = RunName(participant, session, run)
        self.folder = folder
        self.sidecar_path = folder / self.name.file(SIDECAR)
        if self.sidecar_path.exists():
            raise FileExistsError(f"{self.sidecar_path} exists: a run is never overwritten")
        self._files = {}
        try:
            for kind, columns in ((STEP_LOG, BEH_COLUMNS), (FRAMES, FRAME_COLUMNS), (EVENTS, EVENT_COLUMNS)):
                handle = open(folder / self.name.file(kind), "x", encoding="utf-8")  # exclusive: never overwrite
                self._files[kind] = (handle, columns)
                handle.write("\t".join(columns) + "\n")
        except FileExistsError:  # another recorder took this run number: leave no part of a run behind
            for kind, (handle, _) in self._files.items():
                handle.close()
                (folder / self.name.file(kind)).unlink(missing_ok=True)
            raise
        # held until close(), and by the OS only as long as this process lives: recover() reads it as "live"
        fcntl.flock(self._files[STEP_LOG][0].fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        self.sidecar = {"participant": participant, "session": session, "run": run, "status": "running",
                        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "recorder_pid": os.getpid(),
                        "recorder_host": socket.gethostname(), **sidecar}
        write_sidecar(self.sidecar_path, self.sidecar)
        self.rows = 0
        self._closing = threading.Event()
        self._files_lock = threading.Lock()  # no fsync of a file while close() closes it
        self._syncer = threading.Thread(target=_sync_until_closed, args=(weakref.ref(self), self._closing),
                                        name=f"sync run {run}", daemon=True)  # weakly: a recorder dropped is freed
        self._syncer.start()

    @property
    def step_log(self) -> Path:
        """The run's ``_beh.tsv``."""
        return self.folder / self.name.file(STEP_LOG)

    def beh(self, row: dict) -> None:
        self._write(STEP_LOG, row)
        self.rows += 1

    def frame(self, row: dict) -> None:
        self._write(FRAMES, row)

    def event(self, onset: float, trial_type: str, detail: str = "", duration: float = 0.0) -> None:
        self._write(EVENTS, {"onset": onset, "duration": duration, "trial_type": trial_type, "detail": detail})

    def _write(self, kind: str, row: dict) -> None:
        handle, columns = self._files[kind]
        handle.write("\t".join(cell(row.get(c)) for c in columns) + "\n")
        handle.flush()  # in the kernel now: a crash of this process loses nothing; the syncer puts it on disk

    def sync(self) -> None:
        """Flush and fsync every file now."""
        with self._files_lock:
            for handle, _ in self._files.values():
                handle.flush()
            self._fsync()

    def _fsync(self) -> None:
        """Put every file's flushed rows on disk (the caller holds ``_files_lock``)."""
        for handle, _ in self._files.values():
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
            with self._files_lock:
                self._closing.set()
                for handle, _ in self._files.values():
                    handle.close()
            self._syncer.join()


def _sync_until_closed(recorder: "weakref.ref[RunRecorder]", closing: threading.Event) -> None:
    """fsync the recorder's files each :data:`SYNC_EVERY_S` until it is closed or freed (on its own thread)."""
    while not closing.wait(SYNC_EVERY_S):
        run = recorder()
        if run is None:
            return
        with run._files_lock:
            if not closing.is_set():
                run._fsync()
        del run


def cell(value) -> str:
    """A value as a TSV cell: ``n/a`` for None and NaN, ``1``/``0`` for booleans, 6 significant digits."""
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return "n/a" if value != value else f"{value:.6g}"
    return str(value).replace("\t", " ").replace("\n", " ")
