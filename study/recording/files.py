"""The recording's files read and written safely: bounded readers, sidecars and the run lock.

Every file of a recording is read within a size bound and only if it is a regular file
(:func:`read_text`, :func:`read_json_object`, :func:`read_sidecar`, all through
:func:`sim.files.read_bounded`); every sidecar is written atomically in strict JSON
(:func:`write_sidecar`). A run is *live* while its recorder holds an exclusive ``flock``
on its step log; :func:`probe_run` tells a live run from an interrupted one
(docs/recording.md §4).
"""

import errno
import fcntl
import json
import os
import stat
import sys
from contextlib import contextmanager
from pathlib import Path

from sim.files import FOLDER, MISSING, NOT_REGULAR, TOO_LARGE, UnreadableFile, read_bounded, write_json_atomically
from study.errors import InputError
from study.recording.bids import run_of

MAX_SIDECAR_BYTES = 16 * 2**20
"""The largest sidecar read (16 MiB; driverloop writes a few kilobytes)."""
MAX_TABLE_BYTES = 64 * 2**20
"""The largest table read (64 MiB: over 200 hours of steps at the paper's 0.5 s)."""


def write_sidecar(path: Path, document: dict) -> None:
    """A sidecar, atomically, in strict JSON (BIDS readers reject NaN)."""
    write_json_atomically(path, document, indent=2, allow_nan=False)



def check_place(path: Path, kind: str, what: str, consequence: str) -> None:
    """InputError unless ``path`` is absent or is itself a ``kind`` (``file`` or ``folder``),
    not a link: a place a recording writes into (a lock, a staging folder).

    The message names ``path`` and what is there, expected ``what``, and ends with
    ``consequence``.
    """
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    if not (stat.S_ISREG(mode) if kind == "file" else stat.S_ISDIR(mode)):
        found = ("a symbolic link" if stat.S_ISLNK(mode) else "a folder" if stat.S_ISDIR(mode)
                 else "a file" if stat.S_ISREG(mode) else "a device or a pipe")
        raise InputError(f"{path}: expected {what} there, found {found}; {consequence}")


def read_bytes(path: Path, what: str, consequence: str, max_bytes: int | None = None) -> bytes | None:
    """``path``'s bytes, None if there is no such file.

    Read by :func:`sim.files.read_bounded`: only a regular file is read, never a device
    or a pipe, and at most ``max_bytes + 1`` bytes of it.

    Parameters
    ----------
    path : Path
    what : str
        What the file is, in the messages (``sidecar``, ``participants table``).
    consequence : str
        What the refusal means, the messages' last words (``nothing was changed``).
    max_bytes : int, optional
        The largest file read (no bound if None).

    Raises
    ------
    InputError
        One line naming ``path``: not a regular file, larger than ``max_bytes``, or
        unreadable (a folder, no permission ...).
    """
    try:
        return read_bounded(path, max_bytes)
    except UnreadableFile as exc:
        if exc.problem == MISSING:
            return None
        reason = {FOLDER: os.strerror(errno.EISDIR), NOT_REGULAR: "not a regular file",
                  TOO_LARGE: f"more than {max_bytes or 0:,} bytes, the largest {what} read"}.get(exc.problem, exc.detail)
        raise InputError(f"{path}: not a readable {what} ({reason}); {consequence}") from None


def read_text(path: Path, what: str, consequence: str, max_bytes: int | None = None,
              encoding: str = "utf-8") -> str | None:
    """``path``'s text, None if there is no such file (read by :func:`read_bytes`).

    Parameters
    ----------
    path, what, consequence, max_bytes
        As for :func:`read_bytes`.
    encoding : str
        ``utf-8``, or ``utf-8-sig`` to accept a byte-order mark.

    Raises
    ------
    InputError
        As :func:`read_bytes`, and for text that is not in ``encoding``.
    """
    data = read_bytes(path, what, consequence, max_bytes)
    if data is None:
        return None
    try:
        return data.decode(encoding)
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a readable {what} (not UTF-8 text); {consequence}") from None


def read_json_object(path: Path, what: str = "sidecar", consequence: str = "nothing was changed",
                     max_bytes: int | None = None, strict: bool = False, encoding: str = "utf-8") -> dict | None:
    """The JSON object in ``path`` (a sidecar, a dataset file), None if there is no such file.

    Read by :func:`read_text` (regular files only, at most ``max_bytes``).

    Parameters
    ----------
    path : Path
    what, consequence, max_bytes, encoding
        As for :func:`read_text`.
    strict : bool
        Refuse ``NaN`` and ``Infinity``, which Python's ``json`` reads but strict JSON
        readers (BIDS's among them) do not.

    Raises
    ------
    InputError
        One line naming ``path``: unreadable (see :func:`read_text`), not JSON (or not
        strict JSON), nested too deep, a number with too many digits, or not an object.
    """
    text = read_text(path, what, consequence, max_bytes, encoding)
    if text is None:
        return None
    try:
        document = json.loads(text, parse_constant=_no_constant if strict else None)
    except _NotStrictJson as exc:
        raise InputError(f"{path}: not a readable {what} (not JSON: {exc} is not a JSON number); "
                         f"{consequence}") from None
    except RecursionError:
        raise InputError(f"{path}: not a {what} (lists or objects nested too deep); {consequence}") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not a readable {what} (not JSON: {exc}); {consequence}") from None
    except ValueError:  # an integer over Python's integer-string conversion limit
        raise InputError(f"{path}: not a readable {what} (a number with more than {sys.get_int_max_str_digits()} "
                         f"digits); {consequence}") from None
    if not isinstance(document, dict):
        raise InputError(f"{path}: not a {what} (expected a JSON object); {consequence}")
    return document


class _NotStrictJson(Exception):
    """NaN or Infinity in a file: Python's json reads them, BIDS readers (and a strict rewrite) do not."""


def _no_constant(name: str):
    raise _NotStrictJson(name)


def read_sidecar(path: Path, max_bytes: int | None = MAX_SIDECAR_BYTES) -> dict:
    """A run's sidecar (:func:`read_json_object`); :class:`InputError` naming it if it is
    missing, not a regular file (a device or a pipe, which would never end), larger than
    ``max_bytes`` or not a JSON object."""
    document = read_json_object(path, "sidecar", "nothing was changed", max_bytes)
    if document is None:
        raise InputError(f"{path}: the run's sidecar is missing")
    return document


@contextmanager
def probe_run(sidecar_path: Path, exclusive: bool, max_bytes: int | None = MAX_SIDECAR_BYTES):
    """Whether the run of ``sidecar_path`` is live, and its sidecar, read under the run's lock.

    The run's ``_beh.tsv`` is locked without waiting (``flock``, exclusively or shared):
    if its recorder holds it, the run is ``live``; else the lock is held until the block
    ends, and the sidecar, read again under it (the run may have closed since it was
    last read), says whether it is ``interrupted`` (still ``running``) or ``closed``. A
    run without its ``_beh.tsv`` (a crash before it was written) is probed unlocked.

    Parameters
    ----------
    sidecar_path : Path
        The run's ``_beh.json``.
    exclusive : bool
        An exclusive lock (to change the run: :func:`recover`) or a shared one (to read it).
    max_bytes : int, optional
        The largest sidecar read (:data:`MAX_SIDECAR_BYTES`; no bound if None).

    Yields
    ------
    tuple of (str, dict)
        The state, ``live``, ``interrupted`` or ``closed``, and the sidecar. A live run
        whose sidecar already says it has ended is ``closed`` (its recorder writes the
        sidecar last, after syncing every table).

    Raises
    ------
    InputError
        The step log is there but cannot be opened, or the sidecar does not read.
    """
    beh_path = run_of(sidecar_path).step_log
    try:  # without blocking: a pipe in its place would wait for a writer for ever
        fd = os.open(beh_path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        fd = None
    except OSError as exc:
        raise InputError(f"{beh_path}: the run's step log cannot be read ({exc.strerror or exc})") from None
    if fd is not None and not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise InputError(f"{beh_path}: not a run's step log (not a regular file); nothing was changed")
    lock = None if fd is None else open(fd, "rb")
    try:
        blocked = False
        if lock is not None:
            try:
                fcntl.flock(lock.fileno(), (fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH) | fcntl.LOCK_NB)
            except BlockingIOError:
                blocked = True
        sidecar = read_sidecar(sidecar_path, max_bytes)
        running = sidecar.get("status") == "running"
        yield ("closed" if not running else "live" if blocked else "interrupted"), sidecar
    finally:
        if lock is not None:
            lock.close()
