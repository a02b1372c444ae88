"""The values of one run's files, type-checked and bounded (docs/design.md §12.1).

A sidecar's fields are read through :class:`Fields` and a step log through
:func:`read_steps`; every integer and every number that reaches a table, a figure or
a sentence is bounded here, where it is read (:data:`FIELD_LIMITS`, :data:`MAX_COUNT`,
:data:`MAX_MAGNITUDE`), and so is every name (:data:`MAX_NAME_CHARS`).
"""

import csv
import io
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from sim.files import FOLDER, MISSING, NOT_REGULAR, TOO_LARGE, UnreadableFile, read_bounded
from study.errors import InputError
from study.names import MAX_SEED
from study.recording.bids import MAX_SESSION
from study.recording.files import MAX_TABLE_BYTES
from study.recording.protocol import MAX_BLOCKS

STEP_COLUMNS = ("position_m", "fuel_ml", "error_mps2")
"""The step log's columns read; each is a number or ``n/a`` on every row."""
OPTIONAL_STEP_COLUMNS = ("saturated", "late_solve", "cap_bound")
"""Read when present (older step logs lack ``saturated`` and ``cap_bound``): flags, each 0, 1 or ``n/a``
(the levels of the data dictionary, :mod:`study.recording.columns`)."""
MAX_COUNT = 10**9
"""The largest integer a sidecar field may hold (a count, a group), unless :data:`FIELD_LIMITS` says less."""
FIELD_LIMITS = {"seed": MAX_SEED, "position": MAX_BLOCKS, "group": 2 * MAX_BLOCKS - 1, "session": MAX_SESSION}
"""Fields whose integers have a tighter bound: the protocol's limits (docs/recording.md §6)."""
MAX_MAGNITUDE = 1e9
"""The largest magnitude of a number read from a recording (mpg, metres, millilitres, m/s^2): beyond it no
figure or sentence of the analysis would mean anything, and some could not be drawn."""
MAX_NAME_CHARS, MAX_TEXT_CHARS = 64, 4096
"""The longest name that reaches a sentence (a block's, a condition's, an advice mode's), and the longest other text."""
NAMES = ("block", "condition", "advice")


class Fields:
    """A sidecar's fields, type-checked: InputError naming the file and the field."""

    def __init__(self, path: Path, sidecar: dict):
        self.path, self.sidecar = path, sidecar

    def __call__(self, name: str, kind: str, required: bool = False):
        value = self.sidecar.get(name)
        if value is None:
            if required:
                raise InputError(f"{self.path}: field {name} is missing (expected {expected(name, kind)})")
            return None
        integer = isinstance(value, int) and not isinstance(value, bool)
        high = FIELD_LIMITS.get(name, MAX_COUNT)
        ok = {"int": integer and -high <= value <= high, "count": integer and 0 <= value <= high,
              "text": isinstance(value, str) and len(value) <= (MAX_NAME_CHARS if name in NAMES else MAX_TEXT_CHARS),
              "flag": isinstance(value, bool), "number": is_number(value)}[kind]
        if not ok:
            raise InputError(f"{self.path}: field {name} is {shown_value(value)}, expected {expected(name, kind)}")
        return value

    def or_else(self, name: str, kind: str, compute):
        """The field if the sidecar has it (``null``: undefined), else ``compute()``."""
        return self(name, kind) if name in self.sidecar else compute()


def expected(name: str, kind: str) -> str:
    """What field ``name`` of ``kind`` must be, in a message."""
    high = FIELD_LIMITS.get(name, MAX_COUNT)
    return {"int": f"an integer from {-high} to {high}", "count": f"an integer from 0 to {high}",
            "number": f"a finite number of magnitude at most {MAX_MAGNITUDE:g}", "flag": "true or false",
            "text": f"a string of at most {MAX_NAME_CHARS if name in NAMES else MAX_TEXT_CHARS} characters"}[kind]


def shown_value(value) -> str:
    text = json.dumps(value, default=str)
    return text if len(text) <= 40 else text[:37] + "..."


def is_number(x) -> bool:
    """A finite JSON number of magnitude at most :data:`MAX_MAGNITUDE`."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return False
    try:
        return math.isfinite(float(x)) and abs(float(x)) <= MAX_MAGNITUDE
    except OverflowError:
        return False


def check_step_log(path: Path) -> None:
    if not (path.exists() or path.is_symlink()):
        raise InputError(f"{path}: the run's step log is missing (its sidecar is there)")
    if not path.is_file():
        raise InputError(f"{path}: not a run's step log (expected a file, found "
                         f"{'a folder' if path.is_dir() else 'something else'})")


def read_steps(path: Path, running: bool) -> pd.DataFrame:
    """The step log's columns read (:data:`STEP_COLUMNS`, and :data:`OPTIONAL_STEP_COLUMNS`
    present), as numbers. A running run's unfinished last line is left out; an empty file
    (a crash before its header) has no steps."""
    try:
        data = read_bounded(path, MAX_TABLE_BYTES)  # a regular file only: a pipe swapped in would never end
    except UnreadableFile as exc:
        if exc.problem == TOO_LARGE:
            raise InputError(f"{path}: more than {MAX_TABLE_BYTES:,} bytes, the largest step log analyze reads") from None
        reason = {MISSING: "it is gone", FOLDER: "it is a folder", NOT_REGULAR: "not a regular file"}
        raise InputError(f"{path}: the run's step log cannot be read "
                         f"({reason.get(exc.problem, exc.detail)})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a step log (not UTF-8 text, at byte {exc.start})") from None
    if running and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]  # the line being written (or cut off by the crash)
    lines = text.split("\n")
    if lines[-1] == "":
        lines.pop()
    if not lines:
        return pd.DataFrame({c: pd.Series(dtype=float) for c in STEP_COLUMNS})
    header = lines[0].rstrip("\r").split("\t")
    missing = [c for c in STEP_COLUMNS if c not in header]
    if missing:
        raise InputError(f"{path}: not a step log (its header lacks {', '.join(missing)}; expected driverloop's "
                         "tab-separated columns onset_s, block, condition, step, position_m, ...)")
    if len(set(header)) < len(header):
        repeated = next(c for c in header if header.count(c) > 1)
        raise InputError(f"{path}: not a step log (its header names {repeated} twice)")
    for number, line in enumerate(lines[1:], start=2):
        fields = line.count("\t") + 1
        if fields != len(header):
            raise InputError(f"{path}: line {number} has {fields} fields, its header {len(header)} (a ragged row)")
    used = [c for c in (*STEP_COLUMNS, *OPTIONAL_STEP_COLUMNS) if c in header]
    steps = pd.read_csv(io.StringIO("\n".join(lines) + "\n"), sep="\t", usecols=used, dtype=str,
                        keep_default_na=False, na_values=["n/a", ""], quoting=csv.QUOTE_NONE)
    for column in used:
        numbers = pd.to_numeric(steps[column].str.strip(), errors="coerce")
        bad = steps[column].notna() & ~(np.abs(numbers.astype(float)) <= MAX_MAGNITUDE)
        if bad.any():
            index = int(np.flatnonzero(bad.to_numpy())[0])
            raise InputError(f"{path}: line {index + 2}, column {column}: {shown_value(steps[column].iloc[index])} is "
                             f"not a number (expected a finite number of magnitude at most {MAX_MAGNITUDE:g}, or n/a)")
        if column in OPTIONAL_STEP_COLUMNS:
            bad = steps[column].notna() & ~numbers.isin((0, 1))
            if bad.any():
                index = int(np.flatnonzero(bad.to_numpy())[0])
                raise InputError(f"{path}: line {index + 2}, column {column}: {shown_value(steps[column].iloc[index])} "
                                 "is not a flag (expected 0, 1 or n/a)")
        steps[column] = numbers.astype(float)
    return steps
