"""Closing the runs a crash left open (``driverloop recover``, docs/recording.md §4).

A run whose sidecar says ``running`` but whose lock is free was interrupted: its tables
lose their trailing partial line, its events gain an ``aborted`` event, and its sidecar
says ``aborted`` with the rows kept. A live run, whose recorder still holds its lock, is
left alone.
"""

import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path

from study.errors import InputError
from study.recording.bids import EVENTS, FRAMES, SIDECAR, STEP_LOG, RunName, find_runs
from study.recording.files import probe_run, read_sidecar, write_sidecar
from study.recording.recorder import cell

TABLES = (STEP_LOG, FRAMES, EVENTS)
"""The suffixes of a run's three tables."""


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
        parsed = RunName.parse(path.name)
        if parsed is None:
            raise InputError(f"{path}: not a run's file (expected ..._run-N_beh.tsv, _frames.tsv, _events.tsv "
                             "or _beh.json), nor a folder")
        sidecars = [path.parent / parsed[0].file(SIDECAR)]
    else:
        sidecars = [run.sidecar for run in find_runs(path) if run.name is not None and run.has(SIDECAR)]
    running = [p for p in sidecars if read_sidecar(p).get("status") == "running"]  # all read before any change
    for sidecar_path in running:  # and every file of each run to close checked, before any is changed
        _check_run_tables(str(sidecar_path)[: -len("_" + SIDECAR)])
    recovered, live = [], []
    for sidecar_path in running:
        with probe_run(sidecar_path, exclusive=True) as (state, sidecar):
            if state == "live":
                live.append(LiveRun(sidecar_path, sidecar.get("recorder_pid"), sidecar.get("recorder_host")))
            elif state == "interrupted":
                _close_interrupted(str(sidecar_path)[: -len("_" + SIDECAR)], sidecar_path, sidecar)
                recovered.append(sidecar_path)
    return Recovery(tuple(recovered), tuple(live))


def _check_run_tables(prefix: str) -> None:
    """:class:`InputError` naming a run's TSV that is there but is not a file this user can read and write."""
    for suffix in TABLES:
        path = Path(f"{prefix}_{suffix}")
        if not (path.exists() or path.is_symlink()):
            continue  # a table the crash left unwritten: recovery creates it empty
        if not path.is_file():
            raise InputError(f"{path}: not a run's table (expected a file, found "
                             f"{'a folder' if path.is_dir() else 'something else'}); nothing was changed")
        if not os.access(path, os.R_OK | os.W_OK):
            raise InputError(f"{path}: the run's table cannot be read and written by this user; nothing was changed")


def _close_interrupted(prefix: str, sidecar_path: Path, sidecar: dict) -> None:
    kept = {suffix: _drop_partial_line(Path(f"{prefix}_{suffix}")) for suffix in TABLES}
    last_onset = _last_onset(Path(f"{prefix}_{STEP_LOG}"))
    # BIDS requires an event's onset to be a number: the last frame's if no step was logged, else 0
    onset = last_onset if last_onset is not None else _last_onset(Path(f"{prefix}_{FRAMES}"))
    onset = 0.0 if onset is None else onset
    with open(f"{prefix}_{EVENTS}", "a", encoding="utf-8") as handle:
        handle.write("\t".join((cell(onset), "0", "aborted", "run recovered after a crash")) + "\n")
    sidecar.update(status="aborted", recovered=time.strftime("%Y-%m-%dT%H:%M:%S%z"), beh_rows=kept[STEP_LOG],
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
