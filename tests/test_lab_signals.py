"""Signals end a real headless session cleanly: its open run marked aborted, the planner
process ended, one line on stderr and the conventional exit status (128 + signal)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from tests.terminal import as_from_a_terminal

PROTOCOL = ('counterbalance = "fixed"\nlead_vehicle_gap_m = 0.0\n'
            '[practice]\nname = "practice"\ncondition = "passive"\nduration_s = 60.0\n'
            '[[blocks]]\nname = "b"\ncondition = "passive"\nduration_s = 60.0\n')


def start_session(tmp_path: Path) -> tuple[subprocess.Popen, Path, list[psutil.Process]]:
    """A real-time headless session in its own process group, once its first run is recording
    (the planner has answered at least once); returns it, its first sidecar and its children."""
    protocol = tmp_path / "protocol.toml"
    protocol.write_text(PROTOCOL)
    cmd = [str(Path(sys.executable).with_name("driverloop")), "session", "--participant", "P08", "--headless",
           "--synthetic", "human", "--realtime", "--protocol", str(protocol), "--out", str(tmp_path)]
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
    process = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                               start_new_session=True, preexec_fn=as_from_a_terminal)
    prefix = tmp_path / "sub-P08" / "ses-1" / "beh" / "sub-P08_ses-1_task-ecodrive_run-1"
    sidecar, beh = Path(f"{prefix}_beh.json"), Path(f"{prefix}_beh.tsv")
    deadline = time.monotonic() + 90
    while not (sidecar.exists() and beh.exists() and beh.read_text().count("\n") >= 3):
        assert process.poll() is None, process.stderr.read()
        assert time.monotonic() < deadline, "the session never started its first block"
        time.sleep(0.05)
    assert json.loads(sidecar.read_text())["status"] == "running"
    children = psutil.Process(process.pid).children(recursive=True)
    assert children, "the session has no planner process"
    return process, sidecar, children


def assert_gone(children: list[psutil.Process]) -> None:
    _, alive = psutil.wait_procs(children, timeout=10)
    assert alive == []


@pytest.mark.parametrize("signum, status, line, group", [
    (signal.SIGINT, 130, "driverloop: interrupted by SIGINT", True),  # Ctrl-C reaches the whole group
    (signal.SIGTERM, 143, "driverloop: terminated by SIGTERM", False)],
    ids=["sigint-to-the-group", "sigterm"])
def test_a_signal_marks_the_open_run_aborted_ends_the_planner_and_exits_128_plus_the_signal(tmp_path, signum,
                                                                                           status, line, group):
    process, sidecar, children = start_session(tmp_path)
    try:
        if group:
            os.killpg(process.pid, signum)
        else:
            process.send_signal(signum)
        _, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == status
    assert err.splitlines() == [line], err
    document = json.loads(sidecar.read_text())
    assert document["status"] == "aborted" and document["ended_by"] == signal.Signals(signum).name
    assert_gone(children)


def test_after_a_sigkill_of_the_session_its_planner_exits_without_a_traceback(tmp_path):
    process, sidecar, children = start_session(tmp_path)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    assert_gone(children)
    err = process.stderr.read()  # the planner shares the session's stderr; it is closed once the planner is gone
    assert "Traceback" not in err and "Error" not in err, err
    assert json.loads(sidecar.read_text())["status"] == "running"  # for `driverloop recover`
