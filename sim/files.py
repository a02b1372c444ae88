"""Result files that a reader sees whole or not at all.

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
