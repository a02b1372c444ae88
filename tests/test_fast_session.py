"""A headless synthetic session's fast path records what the full path records.

The fast path draws no pixels (the participant perceives the Display), plans in the
session's own process and builds the planner's problems as they are needed (no real-time
deadline); the full path renders every frame and plans in a planner process warmed up
before each block, as for a person. Apart from the measured wall-clock columns, their
recordings are the same (docs/design.md §13.1).
"""

import json

import pandas as pd
import pytest

from study.lab import session as lab_session
from study.lab.live import LiveSettings
from study.lab.protocol import load_protocol
from study.recording.bids import find_runs

WALL_CLOCK_COLUMNS = ("solve_ms", "frame_ms")
WALL_CLOCK_FIELDS = ("started", "ended", "recorder_pid", "frame_ms_p50", "frame_ms_p99")


def record(root, synthetic: str, fast: bool) -> dict:
    protocol = load_protocol(None)
    live = LiveSettings(realtime=False, population_profile=protocol.population_profile,
                        planner_settings=protocol.planner_settings, advice=protocol.advice,
                        preview_s=protocol.preview_s, render=not fast, warm_up=not fast,
                        planner_process=not fast)
    lab_session.run_session(lab_session.SessionOptions(
        participant="P03", session=1, out=root, protocol=protocol, protocol_source="default", headless=True,
        synthetic=synthetic, input_kind="keyboard", device=0, calibration_file=root / "none.json", duration_s=6.0,
        live=live))
    recorded = {}
    for run in find_runs(root):
        for suffix in ("beh.tsv", "frames.tsv", "events.tsv"):
            table = pd.read_csv(run.path(suffix), sep="\t", dtype=str, keep_default_na=False)
            recorded[run.path(suffix).name] = table.drop(columns=[c for c in WALL_CLOCK_COLUMNS if c in table])
        sidecar = json.loads(run.sidecar.read_text())
        recorded[run.sidecar.name] = {k: v for k, v in sidecar.items() if k not in WALL_CLOCK_FIELDS}
    return recorded


@pytest.mark.parametrize("synthetic", ["pedal", "keyboard"])
def test_the_fast_path_records_what_rendering_and_a_warmed_up_planner_process_record(tmp_path, synthetic):
    full, fast = record(tmp_path / "full", synthetic, fast=False), record(tmp_path / "fast", synthetic, fast=True)
    assert sorted(full) == sorted(fast) and len(full) == 16
    for name in full:
        if isinstance(full[name], pd.DataFrame):
            pd.testing.assert_frame_equal(full[name], fast[name], obj=name)
        else:
            assert full[name] == fast[name], name
