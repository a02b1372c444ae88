"""Two recordings compared as a person would compare them: every cell, apart from the wall clock.

A run's measured wall-clock columns (``solve_ms``, ``frame_ms``) and fields (its times,
process, host and frame percentiles) change from one run of the same session to the
next; everything else a session records must not, whichever path or executor made it.
"""

import json
from pathlib import Path

import pandas as pd

from study.recording.bids import find_runs

WALL_CLOCK_COLUMNS = ("solve_ms", "frame_ms")
WALL_CLOCK_FIELDS = ("started", "ended", "recorder_pid", "recorder_host", "frame_ms_p50", "frame_ms_p99")


def recordings(root: Path) -> dict:
    """Every run's tables and sidecar, and each fitted profile, without what the wall clock,
    the process and the root's own path put in them; keyed by file name."""
    recorded = {}
    for run in find_runs(root):
        for suffix in ("beh.tsv", "frames.tsv", "events.tsv"):
            table = pd.read_csv(run.path(suffix), sep="\t", dtype=str, keep_default_na=False)
            recorded[run.path(suffix).name] = table.drop(columns=[c for c in WALL_CLOCK_COLUMNS if c in table])
        sidecar = json.loads(run.sidecar.read_text())
        recorded[run.sidecar.name] = {k: v for k, v in sidecar.items() if k not in WALL_CLOCK_FIELDS}
    for path in Path(root).glob("sub-*/ses-*/beh/*_profile*.json"):
        profile = json.loads(path.read_text())
        recorded[path.name] = {**profile, "created": None,
                               "sources": [str(Path(s).relative_to(root)) for s in profile["sources"]]}
    return recorded


def assert_same_recordings(a: dict, b: dict) -> None:
    """The same files with the same contents (tables cell by cell)."""
    assert sorted(a) == sorted(b)
    for name in a:
        if isinstance(a[name], pd.DataFrame):
            pd.testing.assert_frame_equal(a[name], b[name], obj=name)
        else:
            assert a[name] == b[name], name
