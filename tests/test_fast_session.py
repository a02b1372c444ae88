"""A headless synthetic session's fast path records what the full path records.

The fast path draws no pixels (the participant perceives the Display), plans in the
session's own process and builds the planner's problems as they are needed (no real-time
deadline); the full path renders every frame and plans in a planner process warmed up
before each block, as for a person. Apart from the measured wall-clock columns, their
recordings are the same (docs/design.md §13.1).
"""

import pytest

from study.lab import session as lab_session
from study.lab.live import LiveSettings
from study.lab.protocol import load_protocol
from tests.recordings import assert_same_recordings, recordings


def record(root, synthetic: str, fast: bool) -> dict:
    protocol = load_protocol(None)
    full = LiveSettings.for_protocol(protocol, realtime=False)
    live = LiveSettings.unpaced(protocol) if fast else full
    lab_session.run_session(lab_session.SessionOptions(
        participant="P03", session=1, out=root, protocol=protocol, protocol_source="default", headless=True,
        synthetic=synthetic, input_kind="keyboard", device=0, calibration_file=root / "none.json", duration_s=6.0,
        live=live))
    return recordings(root)


@pytest.mark.parametrize("synthetic", ["pedal", "keyboard"])
def test_the_fast_path_records_what_rendering_and_a_warmed_up_planner_process_record(tmp_path, synthetic):
    full, fast = record(tmp_path / "full", synthetic, fast=False), record(tmp_path / "fast", synthetic, fast=True)
    assert len(full) == 4 * (len(load_protocol(None).blocks) + 1) + 1  # every run's four files, and the fitted profile
    assert_same_recordings(full, fast)
