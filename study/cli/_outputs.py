"""Where a command writes: output folders and files, checked at the edge before any work.

A command checks every place it will write before it runs anything, so that a bad
``--out`` or ``-o`` costs a one-line error (exit 2) rather than a finished study that
cannot be saved. Writability is probed by creating (and removing) a file, since
permission bits say nothing for root or on a read-only mount.
"""

import argparse
import errno
import tempfile
from pathlib import Path

from study.errors import InputError


def _exists(path: Path, flag: str) -> bool:
    """Whether ``path`` exists; a name the system cannot even look up is bad input."""
    try:
        return path.exists()
    except OSError as exc:
        shown = str(path) if len(str(path)) <= 80 else str(path)[:77] + "..."
        raise InputError(f"{flag} {shown}: {exc.strerror or exc}") from None


def _probe_writable(folder: Path, flag: str) -> None:
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise InputError(f"{flag} {folder}: cannot write there ({exc.strerror or exc})") from None


def _create_folder(folder: Path, flag: str) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise InputError(f"{flag} {folder}: a file is in the way (expected a folder)") from None
    except OSError as exc:
        reason = "a file is in the way" if exc.errno == errno.ENOTDIR else (exc.strerror or str(exc))
        raise InputError(f"{flag} {folder}: cannot create the folder ({reason})") from None


def _check_creatable(folder: Path, flag: str) -> None:
    """That ``folder`` exists and can be written, or that its nearest existing parent can."""
    existing = folder
    while not _exists(existing, flag) and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise InputError(f"{flag} {folder}: cannot create the folder (a file is in the way)")
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as exc:
        raise InputError(f"{flag} {folder}: cannot create the folder ({exc.strerror or exc})") from None


def output_folder(path: Path | str, flag: str, results: tuple[str, ...] = (), overwrite: bool = False,
                  create: bool = True) -> Path:
    """The folder a command writes into, created and proven writable.

    Parameters
    ----------
    path : Path or str
        The user's folder.
    flag : str
        The flag that named it, for messages (``--out``).
    results : tuple of str
        Files whose presence means the folder holds an earlier result, which is kept
        unless ``overwrite`` (commands that resume pass none and check their own files).
    overwrite : bool
        Replace an earlier result.
    create : bool
        Create the folder (the default). Without it, only check that it could be: it is
        a writable folder, or its nearest existing parent is one. A command that writes
        to several places checks them all this way before it creates any, so that a bad
        second place leaves no empty first one behind.

    Raises
    ------
    InputError
        The path is empty, names a file, cannot be created or written, or holds an
        earlier result that ``overwrite`` does not allow to replace.
    """
    if str(path).strip() == "":
        raise InputError(f"{flag}: expected a folder, got an empty path")
    folder = Path(path)
    if _exists(folder, flag) and not folder.is_dir():
        raise InputError(f"{flag} {folder}: is a file, expected a folder")
    earlier = [name for name in results if _exists(folder / name, flag)]
    if earlier and not overwrite:
        raise InputError(f"{flag} {folder}: holds an earlier result ({earlier[0]}); "
                         "choose another folder or pass --overwrite")
    if not create:
        _check_creatable(folder, flag)
        return folder
    _create_folder(folder, flag)
    _probe_writable(folder, flag)
    return folder


def output_file(path: Path | str, flag: str, suffixes: tuple[str, ...], overwrite: bool = False) -> Path:
    """A file a command will write, with a known suffix, in a writable folder.

    Parameters
    ----------
    path : Path or str
    flag : str
        For messages (``-o``, ``--plot``).
    suffixes : tuple of str
        The suffixes the command can write (``(".json",)``, ``(".png", ".pdf", ".svg")``).
    overwrite : bool
        Replace an existing file.
    """
    if str(path).strip() == "":
        raise InputError(f"{flag}: expected a file name, got an empty path")
    target = Path(path)
    if _exists(target, flag) and target.is_dir():
        raise InputError(f"{flag} {target}: is a folder, expected a file name ending in {' or '.join(suffixes)}")
    if target.suffix.lower() not in suffixes:
        raise InputError(f"{flag} {target}: expected a file name ending in {' or '.join(suffixes)}")
    if target.exists() and not overwrite:
        raise InputError(f"{flag} {target}: exists; choose another name or pass --overwrite")
    _create_folder(target.parent, flag)
    _probe_writable(target.parent, flag)
    return target


def path_argument(text: str) -> Path:
    """An argparse ``type`` for paths: rejects the empty string, which ``Path`` would read as ".".

    Raises
    ------
    argparse.ArgumentTypeError
        For an empty or blank path (argparse reports it as a one-line usage error).
    """
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a path, got an empty one")
    return Path(text)
