"""A Dask scheduler's address (``--scheduler``): its form checked, and the peer there checked
to speak Dask before Dask itself connects.

Dask's client reads whatever length a peer announces and allocates it at once (its TCP
comm has no bound on a frame), so a port that answers with anything else than a Dask
handshake could make it ask for exabytes. :func:`probe_scheduler` reads the peer's
handshake first, bounded in time by Dask's connect timeout and in size by
:data:`MAX_HANDSHAKE_BYTES`, and unpacks it with Dask's own frame format; only a peer
that sent one is handed to Dask.
"""

import ipaddress
import socket
import struct
import time

from study.errors import InputError

CONNECT_TIMEOUT_S = 10.0
"""How long to try to reach a ``--scheduler`` before giving up with exit 2 (Dask's connect
timeout). A running scheduler answers in well under a second, even over a WAN or TLS;
Dask's own default of 30 s only makes an address that is wrong or down slower to report."""
SCHEMES = ("tcp", "tls")
SCHEDULER_FORM = "a Dask scheduler address HOST:PORT, tcp://HOST:PORT or tls://HOST:PORT"
MAX_HOST_CHARS = 253
"""The longest host name DNS allows (its labels at most 63 characters each)."""
MAX_HANDSHAKE_BYTES = 1 << 20
"""The largest handshake accepted from a scheduler: Dask's is some hundred bytes."""
_LENGTH = struct.Struct("Q")
"""A Dask frame's length prefix: an unsigned 64-bit integer, as its TCP comm writes it."""


def checked_scheduler(address: str | None) -> str | None:
    """``address`` if it has the form of a reachable Dask scheduler address (or is None),
    else an :class:`InputError`.

    The scheme is ``tcp`` (the default) or ``tls``, which needs Dask's TLS certificates
    in its configuration; the host is an IP address or a DNS name; the port is from 1 to
    65535. All is decided before anything is created; whether a scheduler answers there
    is found when connecting (:func:`probe_scheduler`).
    """
    if address is None:
        return None
    try:
        import dask
        from distributed.comm.addressing import get_address_host_port, parse_address
    except ImportError:
        raise InputError("--scheduler needs Dask distributed: pip install 'driverloop[dask]'") from None
    shown = repr(address[:80] + ("..." if len(address) > 80 else ""))
    try:
        scheme, _ = parse_address(address)
        if scheme not in SCHEMES:
            raise ValueError(f"the scheme {scheme[:20]!r} is not tcp or tls")
        host, port = get_address_host_port(address)
        if not 1 <= port <= 65535:
            raise ValueError("expected a port from 1 to 65535")
        _check_host(host)
    except (ValueError, TypeError) as exc:
        reason = " ".join(str(exc).split())[:120]
        raise InputError(f"--scheduler: expected {SCHEDULER_FORM}, got {shown} ({reason})") from None
    if scheme == "tls" and not (dask.config.get("distributed.comm.tls.ca-file", None)
                                and dask.config.get("distributed.comm.tls.client.cert", None)):
        raise InputError(f"--scheduler {shown}: tls:// needs Dask's TLS certificates (distributed.comm.tls.ca-file "
                         "and distributed.comm.tls.client.cert in Dask's configuration); use tcp:// or set them")
    return address


def _check_host(host: str) -> None:
    """ValueError unless ``host`` is an IP address or a DNS name (IDNA-encodable, at most 253
    characters, each label at most 63)."""
    if not host:
        raise ValueError("expected a host")
    try:
        ipaddress.ip_address(host)
        return
    except ValueError:
        pass
    if len(host) > MAX_HOST_CHARS:
        raise ValueError(f"a host name of {len(host)} characters, at most {MAX_HOST_CHARS}")
    try:
        host.encode("idna")
    except UnicodeError:
        raise ValueError("not a host name (each dot-separated label 1 to 63 characters)") from None


def probe_scheduler(address: str) -> None:
    """InputError unless a peer at ``address`` (a checked ``tcp://`` address) sends a Dask
    handshake within :data:`CONNECT_TIMEOUT_S`: its frames announced and sent within
    :data:`MAX_HANDSHAKE_BYTES` and unpacked by Dask's frame format. A ``tls://`` peer
    is left to Dask's TLS handshake."""
    from distributed.comm.addressing import get_address_host_port, parse_address
    from distributed.protocol.utils import unpack_frames

    if parse_address(address)[0] != "tcp":
        return
    host, port = get_address_host_port(address)
    deadline = time.monotonic() + CONNECT_TIMEOUT_S
    try:
        with socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S) as peer:
            (length,) = _LENGTH.unpack(_read(peer, _LENGTH.size, deadline))
            if length > MAX_HANDSHAKE_BYTES:
                raise _NotDask(f"it announced a first message of {length:,} bytes")
            _, missing = unpack_frames(_read(peer, length, deadline), partial=True)
            if sum(missing) > MAX_HANDSHAKE_BYTES:
                raise _NotDask(f"it announced {sum(missing):,} more bytes")
    except _NotDask as exc:
        raise InputError(f"--scheduler {address}: not a Dask scheduler ({exc}); nothing was run") from None
    except (OSError, struct.error, AssertionError) as exc:  # refused, timed out, hung up, or frames that do not unpack
        reason = " ".join(str(exc).split())[:120] or type(exc).__name__
        raise InputError(f"--scheduler {address}: cannot connect to a Dask scheduler ({reason}); "
                         "nothing was run") from None


class _NotDask(Exception):
    """The peer sent something that is not a Dask handshake."""


def _read(peer: socket.socket, n: int, deadline: float) -> bytes:
    """Exactly ``n`` bytes from ``peer`` (OSError if it hangs up, or ``deadline`` of
    :func:`time.monotonic` passes, first)."""
    data = bytearray()
    while len(data) < n:
        left_s = deadline - time.monotonic()
        if left_s <= 0:
            raise TimeoutError(f"no Dask handshake within {CONNECT_TIMEOUT_S:g} s")
        peer.settimeout(left_s)
        chunk = peer.recv(min(n - len(data), 65536))
        if not chunk:
            raise ConnectionError("the peer hung up")
        data += chunk
    return bytes(data)
