"""A signal on a study (reproduce, sweep) ends its pool workers with it: exit 128 + N, one line, no process left."""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from study.errors import signals_deferred
from tests.terminal import as_from_a_terminal

psutil = pytest.importorskip("psutil")  # installed with Dask


def pool_workers(parent: "psutil.Process") -> list:
    """The parent's multiprocessing pool workers (not its resource tracker)."""
    workers = []
    for child in parent.children(recursive=True):
        try:
            if "spawn_main" in " ".join(child.cmdline()):
                workers.append(child)
        except psutil.Error:  # ended while we looked
            pass
    return workers


@pytest.mark.parametrize("command, signum, status, group", [
    ("reproduce", signal.SIGTERM, 143, False), ("sweep", signal.SIGTERM, 143, False),
    ("reproduce", signal.SIGINT, 130, True),  # Ctrl-C in a terminal reaches the workers too
])
def test_a_signal_on_a_study_ends_its_pool_workers_and_exits_128_plus_its_number(command, signum, status, group,
                                                                                tmp_path):
    exe = Path(sys.executable).with_name("driverloop")
    if command == "reproduce":
        argv = ["reproduce", "--runs", "6", "--scenarios", "1", "--controllers", "smpc", "--duration", "100"]
    else:
        grid = tmp_path / "grid.toml"
        grid.write_text('controllers = ["smpc"]\nseeds = {start = 0, count = 6}\nduration_s = 100.0\n')
        argv = ["sweep", str(grid)]
    process = subprocess.Popen([str(exe), *argv, "--workers", "2", "--out", str(tmp_path / "out")],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True,
                               preexec_fn=as_from_a_terminal)
    parent = psutil.Process(process.pid)
    children = []
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(pool_workers(parent)) < 2:
            time.sleep(0.2)
        time.sleep(2.0)  # the workers are importing or running their first episodes
        children = parent.children(recursive=True)
        assert len(pool_workers(parent)) == 2
        if group:
            os.killpg(process.pid, signum)
        else:
            process.send_signal(signum)
        _, err = process.communicate(timeout=30)
        assert process.returncode == status
        word = "interrupted" if signum == signal.SIGINT else "terminated"
        assert err.strip().splitlines() == [f"driverloop: {word} by {signal.Signals(signum).name}"]
        _, alive = psutil.wait_procs(children, timeout=5)
        assert alive == []
    finally:
        for p in [parent, *children]:
            try:
                p.kill()
            except psutil.NoSuchProcess:
                pass


def test_a_signal_arriving_once_a_command_is_over_leaves_its_exit_status_its_own():
    # the command's work over (a main returning 3), then a SIGTERM during the interpreter's
    # shutdown, which has put the default handler back: it used to kill the process (-15)
    program = ("import atexit, os, signal\n"
               "import study.cli\n"
               "study.cli.main = lambda: 3\n"
               "atexit.register(lambda: os.kill(os.getpid(), signal.SIGTERM))\n"
               "study.cli.run()\n")
    done = subprocess.run([sys.executable, "-c", program], cwd=Path(__file__).resolve().parents[1], timeout=60)
    assert done.returncode == 3


def test_once_a_command_is_over_its_ending_signals_are_ignored_by_every_thread():
    # a mask is a thread's: numpy's BLAS and Arrow start threads of their own, to which a
    # SIGTERM went once the shutdown had put the default handler back (-15 on a loaded machine)
    program = ("import atexit, signal\n"
               "import study.cli\n"
               "study.cli.main = lambda: 3\n"
               "atexit.register(lambda: print(signal.getsignal(signal.SIGTERM) == signal.SIG_IGN,\n"
               "                              signal.getsignal(signal.SIGHUP) == signal.SIG_IGN))\n"
               "study.cli.run()\n")
    done = subprocess.run([sys.executable, "-c", program], cwd=Path(__file__).resolve().parents[1], timeout=60,
                          capture_output=True, text=True)
    assert done.returncode == 3 and done.stdout.split() == ["True", "True"]


def test_a_signal_deferred_over_a_block_arrives_once_after_it_even_when_sent_from_another_thread():
    came = []
    before = signal.signal(signal.SIGUSR1, lambda signum, frame: came.append(signum))
    try:
        with signals_deferred((signal.SIGUSR1,)):
            sender = threading.Thread(target=lambda: [os.kill(os.getpid(), signal.SIGUSR1) for _ in range(2)])
            sender.start()
            sender.join()
            time.sleep(0.05)  # time for the main thread to run a handler, were one to run
            assert came == []
        assert came == [signal.SIGUSR1]
    finally:
        signal.signal(signal.SIGUSR1, before)
