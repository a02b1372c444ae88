"""``--scheduler``: its address checked before Dask sees it, and a peer that does not speak
Dask refused in one line before anything is written (issue 31)."""

import socket
import struct
import threading
import time

import pytest

from study.cli import main
from study.errors import InputError
from study.scheduler import checked_scheduler
from tests.test_bad_input import refused

pytest.importorskip("distributed")


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:8786", "127.0.0.1:8786", "tcp://[::1]:8786",
                                     "tcp://scheduler.lab.example.org:8786", "tcp://bücher.example:8786"])
def test_an_address_of_a_tcp_host_and_port_is_accepted(address):
    assert checked_scheduler(address) == address


@pytest.mark.parametrize("address, named", [
    ("tls://127.0.0.1:8786", "certificates"),
    ("tcp://" + "a" * 300 + ":8786", "300 characters"),
    ("tcp://" + "a" * 64 + ".example:8786", "label"),
    ("tcp://a..b:8786", "label"),
    ("ws://127.0.0.1:8786", "scheme"),
    ("inproc://127.0.0.1/1/1", "scheme"),
    ("tcp://127.0.0.1:0", "port"),
    ("tcp://127.0.0.1:70000", "port"),
])
def test_an_address_dask_cannot_use_is_refused_naming_why(address, named):
    with pytest.raises(InputError, match="--scheduler") as refusal:
        checked_scheduler(address)
    assert named in str(refusal.value)


class Listener:
    """A local port that answers every connection with ``reply`` and keeps it open."""

    def __init__(self, reply: bytes):
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port, self.reply, self.peers = self.server.getsockname()[1], reply, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                peer, _ = self.server.accept()
            except OSError:
                return
            self.peers.append(peer)
            peer.sendall(self.reply)

    def close(self):
        self.server.close()
        for peer in self.peers:
            peer.close()


@pytest.mark.parametrize("reply", [b"HTTP/1.1 400 Bad Request\r\n\r\n" * 4, struct.pack("Q", 2 ** 63),
                                   struct.pack("Q", 16) + b"\xff" * 16, b""],
                         ids=["garbage", "an-8-EiB-frame", "frames-that-do-not-unpack", "silence-then-hang-up"])
def test_a_port_that_does_not_speak_dask_is_refused_within_10_s_with_nothing_written(tmp_path, capsys, reply):
    listener = Listener(reply)
    if not reply:
        listener.reply = b""
        threading.Timer(1.0, listener.close).start()
    try:
        started = time.monotonic()
        refused(capsys, tmp_path, ["cohort", "--synthetic", "perfect", "--participants", "1", "--duration", "1",
                                   "--scheduler", f"tcp://127.0.0.1:{listener.port}", "--out",
                                   str(tmp_path / "root")], "--scheduler")
        assert time.monotonic() - started < 10.0
    finally:
        listener.close()
