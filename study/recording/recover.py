"""Closing the runs a crash left open (``driverloop recover``, docs/recording.md §4).

A run whose sidecar says ``running`` but whose lock is free was interrupted: its tables
lose their trailing partial line, its events gain an ``aborted`` event, and its sidecar
says ``aborted`` with the rows kept. A live run, whose recorder still holds its lock, is
left alone.
"""

import math
import os
import socket
import time
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

from study.errors import InputError
from study.recording.bids import EVENTS, FRAMES, SIDECAR, STEP_LOG, RunName, find_runs, run_of
from study.recording.columns import BEH_COLUMNS, EVENT_COLUMNS, FRAME_COLUMNS
from study.recording.files import (MAX_SIDECAR_BYTES, MAX_TABLE_BYTES, probe_run, read_bytes, read_json_object,
                                   read_sidecar, write_sidecar)
from study.recording.recorder import cell

TABLES = (STEP_LOG, FRAMES, EVENTS)
"""The suffixes of a run's three tables."""
COLUMNS = {STEP_LOG: BEH_COLUMNS, FRAMES: FRAME_COLUMNS, EVENTS: EVENT_COLUMNS}
NOTHING_CHANGED = "nothing was changed"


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
    """What :func:`recover` did: the sidecars it closed as ``aborted``, the live runs it
    skipped, and the step logs it found without a sidecar (``orphans``), which it cannot close."""

    recovered: tuple[Path, ...]
    live: tuple[LiveRun, ...]
    orphans: tuple[Path, ...] = ()


ORPHAN_ADVICE = ("a step log without its sidecar (the recorder stopped before writing it): nothing can close it; "
                 "move it out of the recordings, with its _frames.tsv and _events.tsv, or delete them")
"""What to do with an orphan step log, as ``recover`` and ``analyze`` say it."""


@dataclass(frozen=True)
class _Closing:
    """How one interrupted run will be closed, decided before anything is changed."""

    sidecar_path: Path
    sidecar: dict
    tables: dict  # path -> (bytes it keeps, or None to create it with its header)
    event: str | None  # the ``aborted`` event's line, None if a retry already wrote it


def recover(path: Path) -> Recovery:
    """Close every interrupted run under ``path`` (a run's file, a session folder or above).

    A trailing partial line of each TSV is dropped, an ``aborted`` event is added, and
    the sidecar is marked ``aborted`` with the number of rows kept. Runs already closed
    are left alone, and so are live runs, whose recorder still holds the run's lock:
    they are listed in :attr:`Recovery.live`, untouched. Every run to close is read
    and checked, and its closing decided, before the first file is changed; the sidecar
    is written last, so that a recovery interrupted midway is finished by the next one,
    which gives the same files (the ``aborted`` event is not added twice).

    Parameters
    ----------
    path : Path
        A run's file, a session folder or any folder above it.

    Returns
    -------
    Recovery
        The sidecars changed, the live runs skipped and the step logs without a sidecar.

    Raises
    ------
    InputError
        ``path`` is neither a folder nor a run's file, a sidecar is missing, unreadable
        or not strict JSON (NaN cannot be written back), or a table of a run to close is
        a folder, not UTF-8 text, too large, or cannot be read and written. Nothing is
        changed then.
    """
    path = Path(path)
    orphans = []
    if path.is_file():
        parsed = RunName.parse(path.name)
        if parsed is None:
            raise InputError(f"{path}: not a run's file (expected ..._run-N_beh.tsv, _frames.tsv, _events.tsv "
                             "or _beh.json), nor a folder")
        sidecars = [path.parent / parsed[0].file(SIDECAR)]
    elif path.is_dir():
        runs = [run for run in find_runs(path) if run.name is not None]
        sidecars = [run.sidecar for run in runs if run.has(SIDECAR)]
        orphans = [run.step_log for run in runs if not run.has(SIDECAR)]
    else:
        raise InputError(f"{path}: not a run's file nor a folder (a device, a pipe or a broken link)")
    running = [p for p in sidecars if read_sidecar(p).get("status") == "running"]  # all read before any change
    recovered, live = [], []
    with ExitStack() as locks:  # every run to close stays locked from its plan to its closing
        closings = []
        for sidecar_path in running:
            state, sidecar = locks.enter_context(probe_run(sidecar_path, exclusive=True))
            if state == "live":
                live.append(LiveRun(sidecar_path, sidecar.get("recorder_pid"), sidecar.get("recorder_host")))
            elif state == "interrupted":
                closings.append(_plan(sidecar_path))
        for closing in closings:
            _close(closing)
            recovered.append(closing.sidecar_path)
    return Recovery(tuple(recovered), tuple(live), tuple(orphans))


def _plan(sidecar_path: Path) -> _Closing:
    """How to close the interrupted run of ``sidecar_path``; InputError for what cannot be finished."""
    run = run_of(sidecar_path)
    folder = sidecar_path.parent
    if not os.access(folder, os.W_OK | os.X_OK):  # the sidecar is replaced, a missing table created, there
        raise InputError(f"{folder}: the run's folder cannot be written by this user; {NOTHING_CHANGED}")
    sidecar = read_json_object(sidecar_path, "sidecar", NOTHING_CHANGED, MAX_SIDECAR_BYTES, strict=True)
    tables, rows, last = {}, {}, {}
    for suffix in TABLES:
        table = run.path(suffix)
        if not (table.exists() or table.is_symlink()):
            tables[table], rows[suffix], last[suffix] = None, 0, None  # the crash left it unwritten
            continue
        if table.is_file() and not os.access(table, os.R_OK | os.W_OK):
            raise InputError(f"{table}: the run's table cannot be read and written by this user; {NOTHING_CHANGED}")
        data = read_bytes(table, "run's table", NOTHING_CHANGED, MAX_TABLE_BYTES)
        if data is None:
            raise InputError(f"{table}: not a run's table (a broken link); {NOTHING_CHANGED}")
        kept = data[: data.rfind(b"\n") + 1]  # cut before decoding: the crash may have cut a character
        try:
            lines = kept.decode("utf-8").split("\n")[:-1]
        except UnicodeDecodeError:
            raise InputError(f"{table}: not a readable run's table (not UTF-8 text); {NOTHING_CHANGED}") from None
        tables[table] = kept
        rows[suffix], last[suffix] = max(len(lines) - 1, 0), lines[-1] if len(lines) > 1 else None
    events = last[EVENTS]
    done = events is not None and events.split("\t")[2:3] == ["aborted"]
    last_onset = _onset(last[STEP_LOG])
    # BIDS requires an event's onset to be a number: the last frame's if no step was logged, else 0
    onset = last_onset if last_onset is not None else _onset(last[FRAMES])
    event = None if done else "\t".join((cell(0.0 if onset is None else onset), "0", "aborted",
                                          "run recovered after a crash")) + "\n"
    sidecar.update(status="aborted", recovered=time.strftime("%Y-%m-%dT%H:%M:%S%z"), beh_rows=rows[STEP_LOG],
                   last_onset_s=last_onset)
    return _Closing(sidecar_path, sidecar, tables, event)


def _close(closing: _Closing) -> None:
    """Carry out a closing: tables cut after their last line (or created), the event, then the sidecar."""
    for table, kept in closing.tables.items():
        if kept is None:
            columns = COLUMNS[next(s for s in TABLES if table.name.endswith("_" + s))]
            table.write_text("\t".join(columns) + "\n", encoding="utf-8")
        elif table.stat().st_size > len(kept):
            with open(table, "r+b") as handle:
                handle.truncate(len(kept))
    if closing.event is not None:
        events = next(t for t in closing.tables if t.name.endswith("_" + EVENTS))
        with open(events, "a", encoding="utf-8") as handle:
            handle.write(closing.event)
    write_sidecar(closing.sidecar_path, closing.sidecar)


def _onset(line: str | None) -> float | None:
    """The onset in a table's line (its first cell), None if there is no finite one."""
    try:
        onset = float(line.split("\t")[0]) if line is not None else math.nan
    except ValueError:
        return None
    return onset if math.isfinite(onset) else None
