"""Result files that a reader sees whole or not at all, and files read within bounds.

Every result, sidecar and profile JSON file of driverloop is written through
:func:`write_json_atomically`: the text goes to a temporary file in the same folder,
is fsynced, and replaces the target in one rename. A crash leaves the old file or the
new one, never half of either. The file gets the permissions an ordinary ``open``
would give it (0666 less the umask), like the TSV and Parquet files beside it, so
another lab account that can read the data can read its metadata too.
"""

import json
import os
import secrets
import stat
from pathlib import Path


def _create_temporary_beside(path: Path) -> tuple[int, Path]:
    """A new file beside ``path``, opened for writing with mode 0666: the kernel applies the
    umask, as for any ``open`` (``tempfile.mkstemp`` would force 0600, and reading the umask
    means setting it, which races with other threads creating files)."""
    while True:
        tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:
            continue


def write_text_atomically(path: Path, text: str) -> None:
    """Replace ``path`` with ``text`` in one rename, with ordinary file permissions."""
    path = Path(path)
    fd, tmp = _create_temporary_beside(path)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_json_atomically(path: Path, document, indent: int | None = None, allow_nan: bool = True) -> None:
    """Write ``document`` as JSON so that a reader sees the whole file or none of it.

    Values JSON cannot hold (paths, numpy scalars) are written as their ``str``.
    """
    text = json.dumps(document, indent=indent, allow_nan=allow_nan, default=str)
    write_text_atomically(path, text + "\n")


MISSING, FOLDER, NOT_REGULAR, TOO_LARGE, UNREADABLE = "missing", "folder", "not regular", "too large", "unreadable"
"""Why :func:`read_bounded` refused a file (:attr:`UnreadableFile.problem`)."""


class UnreadableFile(Exception):
    """A file :func:`read_bounded` refused, and why.

    Parameters
    ----------
    problem : str
        :data:`MISSING`, :data:`FOLDER`, :data:`NOT_REGULAR` (a device or a pipe),
        :data:`TOO_LARGE` or :data:`UNREADABLE` (any other system error).
    detail : str
        The system's words for an unreadable file (``Permission denied``), else "".
    """

    def __init__(self, problem: str, detail: str = ""):
        super().__init__(problem if not detail else f"{problem} ({detail})")
        self.problem, self.detail = problem, detail


def read_bounded(path: Path, max_bytes: int | None) -> bytes:
    """The bytes of the regular file ``path``, of at most ``max_bytes`` (no bound if None).

    Every hardened reader of driverloop (configuration, profiles, sidecars, dataset
    files) reads through this one function, which each maps to its own one-line error.
    A device or a pipe, which would never end or would wait for a writer for ever, is
    refused before it is opened (and again once opened, should it have been swapped in
    meanwhile); at most ``max_bytes + 1`` bytes are ever read.

    Raises
    ------
    UnreadableFile
        Naming the problem: missing, a folder, not a regular file, too large or unreadable.
    """
    try:
        mode = os.stat(path).st_mode
        if stat.S_ISDIR(mode):
            raise UnreadableFile(FOLDER)
        if not stat.S_ISREG(mode):
            raise UnreadableFile(NOT_REGULAR)
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with open(fd, "rb") as handle:
            mode = os.fstat(fd).st_mode
            if stat.S_ISDIR(mode):
                raise UnreadableFile(FOLDER)
            if not stat.S_ISREG(mode):
                raise UnreadableFile(NOT_REGULAR)
            data = handle.read() if max_bytes is None else handle.read(max_bytes + 1)
    except FileNotFoundError:
        raise UnreadableFile(MISSING) from None
    except IsADirectoryError:
        raise UnreadableFile(FOLDER) from None
    except OSError as exc:
        raise UnreadableFile(UNREADABLE, exc.strerror or type(exc).__name__) from None
    if max_bytes is not None and len(data) > max_bytes:
        raise UnreadableFile(TOO_LARGE)
    return data
