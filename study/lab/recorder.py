"""Crash-safe recording of lab sessions in a BIDS-style folder (DESIGN 4).

``sub-<id>/ses-<n>/`` holds one run per block, ``sub-<id>_ses-<n>_task-ecodrive_run-<r>_*``:

* ``_beh.tsv``: one row per control step;
* ``_frames.tsv``: one row per frame (pedals, speed, frame time);
* ``_events.tsv``: ``onset``, ``duration``, ``trial_type``, ``detail``;
* ``_beh.json``: the sidecar (participant, session, condition, group, seed, device,
  profile before and after, dropped frames, late solves, status).

Rows are flushed as they are written and fsynced at least every second, so a crash
loses at most the last second; files are created exclusively, so nothing is ever
overwritten: a new run takes the next run number. A run whose sidecar still says
``running`` was interrupted; :func:`recover` closes it as ``aborted``.
"""

import json
import os
import re
import time
from pathlib import Path

from sim.files import write_json_atomically

BEH_COLUMNS = (
    "onset_s", "block", "condition", "step", "position_m", "speed_mps", "advised_control_mps2",
    "applied_control_mps2", "error_mps2", "error_bin", "target_speed_mps", "fuel_ml", "advised_speed_mps",
    "next_light", "light_phase", "light_countdown_s", "gap_m", "solve_ms", "late_solve",
)
FRAME_COLUMNS = ("onset_s", "frame", "throttle", "brake", "applied_control_mps2", "speed_mps", "position_m",
                 "frame_ms", "paused")
EVENT_COLUMNS = ("onset", "duration", "trial_type", "detail")
SYNC_EVERY_S = 0.5
RUN_PATTERN = re.compile(r"_run-(\d+)_beh\.json$")


def session_folder(root: Path, participant: str, session: int) -> Path:
    return Path(root) / f"sub-{participant}" / f"ses-{session}"


def next_run_number(folder: Path) -> int:
    """One more than the highest run recorded in ``folder`` (runs are never overwritten)."""
    runs = [int(m.group(1)) for p in folder.glob("*_beh.json") if (m := RUN_PATTERN.search(p.name))]
    return max(runs, default=0) + 1


def write_sidecar(path: Path, document: dict) -> None:
    """A sidecar, atomically, in strict JSON (BIDS readers reject NaN)."""
    write_json_atomically(path, document, indent=2, allow_nan=False)


class RunRecorder:
    """Writes one run (block) of a session.

    Parameters
    ----------
    folder : Path
        The session folder ``sub-<id>/ses-<n>``.
    participant : str
    session, run : int
    sidecar : dict
        What the sidecar records besides status and counts (condition, seed, device ...).
    """

    def __init__(self, folder: Path, participant: str, session: int, run: int, sidecar: dict):
        folder.mkdir(parents=True, exist_ok=True)
        self.prefix = folder / f"sub-{participant}_ses-{session}_task-ecodrive_run-{run}"
        self.sidecar_path = Path(f"{self.prefix}_beh.json")
        if self.sidecar_path.exists():
            raise FileExistsError(f"{self.sidecar_path} exists: a run is never overwritten")
        self._files = {}
        for kind, columns in (("beh", BEH_COLUMNS), ("frames", FRAME_COLUMNS), ("events", EVENT_COLUMNS)):
            handle = open(f"{self.prefix}_{kind}.tsv", "x", encoding="utf-8")  # exclusive: never overwrite
            handle.write("\t".join(columns) + "\n")
            self._files[kind] = (handle, columns)
        self.sidecar = {"participant": participant, "session": session, "run": run, "status": "running",
                        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), **sidecar}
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
        """Finish the run: sync everything and mark the sidecar ``complete`` (or ``aborted``)."""
        self.sync()
        for handle, _ in self._files.values():
            handle.close()
        self.update_sidecar(status=status, ended=time.strftime("%Y-%m-%dT%H:%M:%S%z"), beh_rows=self.rows, **fields)


def _cell(value) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return "n/a" if value != value else f"{value:.6g}"
    return str(value).replace("\t", " ").replace("\n", " ")


def recover(path: Path) -> list[Path]:
    """Close every interrupted run under ``path`` (a run's file, a session folder or above).

    A trailing partial line of each TSV is dropped, an ``aborted`` event is added, and
    the sidecar is marked ``aborted`` with the number of rows kept. Runs already closed
    are left alone. Returns the sidecars it changed.
    """
    path = Path(path)
    if path.is_file():
        sidecars = [Path(re.sub(r"_(beh|frames|events)\.(tsv|json)$", "_beh.json", str(path)))]
    else:
        sidecars = sorted(path.rglob("*_beh.json"))
    changed = []
    for sidecar_path in sidecars:
        sidecar = json.loads(sidecar_path.read_text())
        if sidecar.get("status") != "running":
            continue
        prefix = str(sidecar_path)[: -len("_beh.json")]
        kept = {kind: _drop_partial_line(Path(f"{prefix}_{kind}.tsv")) for kind in ("beh", "frames", "events")}
        last_onset = _last_onset(Path(f"{prefix}_beh.tsv"))
        with open(f"{prefix}_events.tsv", "a", encoding="utf-8") as handle:
            handle.write("\t".join((_cell(last_onset), "0", "aborted", "run recovered after a crash")) + "\n")
        sidecar.update(status="aborted", recovered=time.strftime("%Y-%m-%dT%H:%M:%S%z"), beh_rows=kept["beh"],
                       last_onset_s=last_onset)
        write_sidecar(sidecar_path, sidecar)
        changed.append(sidecar_path)
    return changed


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
