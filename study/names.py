"""Names and seeds that reach file names and random streams, checked once for every command.

A name (a scenario's, a variant's, a driver's, a block's, a ``--label``) becomes part
of file names, so it follows :data:`NAME_PATTERN`: no separator, ``..`` or control
character can reach a path. A seed is an integer from 0 to :data:`MAX_SEED`, the one limit
every command and file shares: ``reproduce`` and ``sweep`` had it first, and a larger
integer would overflow the 64-bit columns of a summary or a recording.
"""

import re

from study.errors import InputError

NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")
"""A name that becomes part of file names: letters, digits, ``.``, ``_`` and ``-``,
at most 64 characters, not starting with ``.`` or ``-``."""
NAME_FORM = "a name of letters, digits, '.', '_' or '-' (at most 64, not starting with '.' or '-')"
MAX_SEED = 2**32 - 1
"""Seeds are integers from 0 to this, on the command line and in every file."""


def checked_name(text: str, what: str) -> str:
    """``text`` if it may be part of a file name, else an :class:`InputError` naming ``what``.

    Parameters
    ----------
    text : str
        The name (a label, a variant, a driver, a scenario's name).
    what : str
        The flag or key that gave it, for the message (``--label``).
    """
    if not isinstance(text, str) or not NAME_PATTERN.fullmatch(text):
        raise InputError(f"{what}: expected {NAME_FORM}, got {str(text)[:80]!r}")
    return text


def check_seed(seed: int, flag: str = "--seed") -> int:
    """A seed from the command line: an integer from 0 to :data:`MAX_SEED`."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise InputError(f"{flag}: expected an integer from 0 to {MAX_SEED}, got {str(seed)[:40]}")
    return seed
