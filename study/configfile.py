"""Reading TOML configuration into frozen dataclasses, validated at the edge.

A table maps one-to-one onto a dataclass: its keys are the dataclass's field names and
nested tables are nested dataclasses. Unknown keys, wrong types and values that break a
dataclass's own invariants (:class:`sim.validation.InvalidField`) are reported as one
line naming the file and the dotted key. Numbers are never coerced from strings.
"""

import contextlib
import dataclasses
import re
import tomllib
import types
import typing
from pathlib import Path
from typing import Any

from sim.files import FOLDER, MISSING, NOT_REGULAR, TOO_LARGE, UNREADABLE, UnreadableFile, read_bounded
from sim.validation import InvalidField
from study.errors import InputError

MAX_TOML_BYTES = 4 * 2**20
"""The largest configuration file read (scenarios, protocols and grids are a few kilobytes)."""
MAX_KEYS = 50_000
"""The most ``=`` a configuration file holds (its keys, with settings' own): a protocol has
some forty; tomllib takes about a second for this many."""
MAX_KEY_PARTS = 32
"""The most parts of a dotted key (``a.b.c`` has three): tomllib's work grows with the
square of a key's parts (150,000 of them take all the memory there is)."""
_DOTTED_TOO_DEEP = re.compile(
    rf"""(?<![A-Za-z0-9_-])(?:(?>[A-Za-z0-9_-]+|"[^"\n]*"|'[^'\n]*')[ \t]*\.[ \t]*){{{MAX_KEY_PARTS}}}""")
"""A dotted key of more than :data:`MAX_KEY_PARTS` parts (each part bare or quoted), found in
time linear in the text: a bare part is tried only from the start of a word."""
MAX_INTEGER = 2**63 - 1
"""The largest integer a configuration holds (a 64-bit integer: seeds, counts, sizes)."""
MAX_MAGNITUDE = 1e12
"""The largest magnitude of a number a configuration holds: far beyond any physical
quantity of a scenario or protocol (a kilometre is 1e3 m, a day 9e4 s), small enough
that squares and sums of it stay finite where they reach a solver or a JSON sidecar."""


def read_toml(path: Path) -> dict:
    """The parsed TOML file, or an :class:`InputError` naming the file and the problem.

    Read by :func:`sim.files.read_bounded` (regular files of at most
    :data:`MAX_TOML_BYTES` only), and refused before it is parsed if it holds more than
    :data:`MAX_KEYS` keys or a dotted key of more than :data:`MAX_KEY_PARTS` parts, which
    bounds the parser's work. A file that starts with a UTF-8 byte-order mark is
    refused with that reason: TOML readers (Python's ``tomllib`` among them) do not accept
    one, so such a file would work here and fail elsewhere.
    """
    try:
        data = read_bounded(path, MAX_TOML_BYTES)
    except UnreadableFile as exc:
        raise InputError(f"{path}: " + _REFUSED[exc.problem].format(detail=exc.detail)) from None
    if data.startswith(b"\xef\xbb\xbf"):
        raise InputError(f"{path}: starts with a byte-order mark; save it as UTF-8 without BOM")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a UTF-8 text file") from None
    check_toml_shape(text, str(path))
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:
        raise InputError(f"{path}: not a configuration file (arrays or tables nested too deeply)") from None


def check_toml_shape(text: str, source: str) -> None:
    """InputError naming ``source`` if ``text`` holds more than :data:`MAX_KEYS` keys or a
    dotted key of more than :data:`MAX_KEY_PARTS` parts, checked before it is parsed."""
    if text.count("=") > MAX_KEYS:
        raise InputError(f"{source}: more than {MAX_KEYS:,} keys, expected a configuration file")
    if _DOTTED_TOO_DEEP.search(text):
        raise InputError(f"{source}: a dotted key of more than {MAX_KEY_PARTS} parts, expected a configuration file")


_REFUSED = {MISSING: "no such file", FOLDER: "is a directory, expected a TOML file",
            NOT_REGULAR: "not a regular file (a device or a pipe), expected a TOML file",
            TOO_LARGE: f"more than {MAX_TOML_BYTES:,} bytes, expected a configuration file",
            UNREADABLE: "cannot read the file ({detail})"}
"""What :func:`read_toml` says of a file :func:`sim.files.read_bounded` refused."""


def build(cls: type, data: Any, source: str, key: str = "") -> Any:
    """An instance of dataclass ``cls`` from the mapping ``data``.

    Parameters
    ----------
    cls : dataclass type
    data : mapping
        Parsed TOML; missing keys take the dataclass defaults.
    source : str
        Names the input in error messages (usually the file path).
    key : str
        Dotted path of ``data`` within the file ("" for the top level).
    """
    if not isinstance(data, dict):
        raise _error(source, key, "a table", data)
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    for name in data:
        if name not in names:
            raise InputError(f"{source}: unknown key '{_join(key, name)}' (expected one of: {', '.join(names)})")
    values = {name: _convert(hints[name], data[name], source, _join(key, name)) for name in names if name in data}
    try:
        return cls(**values)
    except InvalidField as exc:
        raise _error(source, _join(key, exc.field), exc.expected, exc.got) from None


def _convert(hint: Any, value: Any, source: str, key: str) -> Any:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if dataclasses.is_dataclass(hint):
        return build(hint, value, source, key)
    if origin in (typing.Union, types.UnionType):  # the first option the value converts to, else the first's error
        first, *others = [option for option in args if option is not type(None)]
        try:
            return _convert(first, value, source, key)
        except InputError:
            for option in others:
                with contextlib.suppress(InputError):
                    return _convert(option, value, source, key)
            raise
    if hint is bool:
        if not isinstance(value, bool):
            raise _error(source, key, "true or false", value)
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int) or abs(value) > MAX_INTEGER:
            raise _error(source, key, f"an integer within ±{MAX_INTEGER}", value)
        return value
    if hint is float:
        if (isinstance(value, bool) or not isinstance(value, int | float)
                or not abs(value) <= MAX_MAGNITUDE):  # an int too large for a float compares without converting
            raise _error(source, key, f"a finite number within ±{MAX_MAGNITUDE:g}", value)
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise _error(source, key, "a string", value)
        return value
    if origin is tuple:
        if not isinstance(value, list):
            raise _error(source, key, "an array", value)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], item, source, f"{key}[{i}]") for i, item in enumerate(value))
        if len(value) != len(args):
            raise _error(source, key, f"an array of {len(args)} items", value)
        return tuple(_convert(a, item, source, f"{key}[{i}]") for i, (a, item) in enumerate(zip(args, value)))
    raise TypeError(f"configuration type {hint!r} of '{key}' is not supported")  # a programming error


def _join(key: str, name: str) -> str:
    return f"{key}.{name}" if key else name


def _error(source: str, key: str, expected: str, got: Any) -> InputError:
    shown = repr(got) if not isinstance(got, int) or abs(got) < 10**60 else f"an integer of {len(str(abs(got)))} digits"
    if len(shown) > 60:
        shown = shown[:57] + "..."
    return InputError(f"{source}: '{key}': expected {expected}, got {shown}")
