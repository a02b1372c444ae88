"""Reading recorded tracking errors for fits: session folders, TSV, CSV or Parquet files.

A file holds one row per control step with a column ``error_mps2`` (continuous) or
``error_bin``, and optionally ``run``; transitions never cross runs. A folder is searched
for the lab recorder's ``*_beh.tsv`` files, each one run (found by
:func:`study.recording.bids.find_runs`). A missing value breaks a run in two (no transition is counted across it). Every other value must be a finite number
(``error_mps2``) or a bin index, an integer from 0 to :data:`~drivermodel.fitting.MAX_BINS` - 1
(``error_bin``); the first one that is not is named with its file, column and row.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from drivermodel.fitting import MAX_BINS
from study.errors import InputError
from study.recording.bids import STEP_LOG, find_runs

SUFFIXES = (".tsv", ".csv", ".parquet")


@dataclass(frozen=True, eq=False)
class ErrorRun:
    """One uninterrupted run: continuous errors or bins, and where it came from."""

    source: str
    errors_mps2: np.ndarray | None
    bins: np.ndarray | None

    def __len__(self) -> int:
        return len(self.errors_mps2 if self.errors_mps2 is not None else self.bins)


def input_files(paths: list[str]) -> list[Path]:
    """The data files named, with folders expanded to their ``*_beh.tsv`` files."""
    files = []
    for text in paths:
        path = Path(text)
        if path.is_dir():
            found = [run.step_log for run in find_runs(path) if run.has(STEP_LOG)]
            if not found:
                raise InputError(f"{path}: a folder with no runs' step logs (expected "
                                 "sub-<label>_ses-<n>_task-<name>_run-<n>_beh.tsv files below it)")
            files += found
        elif not path.exists():
            raise InputError(f"{path}: no such file or folder")
        elif path.suffix.lower() not in SUFFIXES:
            raise InputError(f"{path}: expected a .tsv, .csv or .parquet file or a session folder")
        else:
            files.append(path)
    return files


def read_table(path: Path) -> pd.DataFrame:
    try:
        if path.suffix.lower() == ".parquet":
            return pd.read_parquet(path)
        return pd.read_csv(path, sep="\t" if path.suffix.lower() == ".tsv" else ",")
    except Exception as exc:  # any parser's failure is the file's fault here
        reason = " ".join(str(exc).split())  # one line: parsers' messages can hold newlines
        raise InputError(f"{path}: cannot be read as a table ({type(exc).__name__}: {reason[:120]})") from None


def _refuse_first(path: Path, column: pd.Series, bad: pd.Series, expected: str) -> None:
    """Raise an InputError naming the file, column and row of the first ``bad`` cell, if any."""
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        value = column.iloc[row]
        shown = repr(value.item() if isinstance(value, np.generic) else value)  # numbers plain, text quoted
        raise InputError(f"{path}: '{column.name}' row {row + 1}: expected {expected}, got {shown}")


def read_runs(path: Path) -> list[ErrorRun]:
    """The runs in one file."""
    table = read_table(path)
    column = "error_mps2" if "error_mps2" in table else "error_bin" if "error_bin" in table else None
    if column is None:
        raise InputError(f"{path}: expected a column 'error_mps2' or 'error_bin', found {list(table.columns)[:12]}")
    values = pd.to_numeric(table[column], errors="coerce")
    _refuse_first(path, table[column], values.isna() & table[column].notna(), "a number")
    values = values.astype(float)  # nullable integer columns too: a missing value is NaN
    if column == "error_mps2":
        _refuse_first(path, table[column], values.notna() & ~np.isfinite(values), "a finite number (m/s^2)")
    else:
        _refuse_first(path, table[column],
                      values.notna() & ((values != np.round(values)) | (values < 0) | (values >= MAX_BINS)),
                      f"a bin index, an integer from 0 to {MAX_BINS - 1}")
    groups = table.groupby("run", sort=False).indices.values() if "run" in table else [np.arange(len(table))]
    runs = []
    for index in groups:
        series = values.to_numpy(dtype=float)[np.sort(index)]
        # a missing value splits the run: no transition is counted across it
        for piece in np.split(series, np.flatnonzero(np.isnan(series))):
            piece = piece[~np.isnan(piece)]
            if piece.size:
                runs.append(ErrorRun(str(path), piece if column == "error_mps2" else None,
                                     piece.astype(np.int64) if column == "error_bin" else None))
    return runs
