"""Reading recorded tracking errors for fits: session folders, TSV, CSV or Parquet files.

A file holds one row per control step with a column ``error_mps2`` (continuous) or
``error_bin``, and optionally ``run``; transitions never cross runs. A folder is searched
for the lab recorder's ``*_beh.tsv`` files, each one run. A missing value breaks a run
in two (no transition is counted across it).
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from study.errors import InputError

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
            found = sorted(path.rglob("*_beh.tsv"))
            if not found:
                raise InputError(f"{path}: a folder with no *_beh.tsv session files")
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
        raise InputError(f"{path}: cannot be read as a table ({type(exc).__name__}: {str(exc)[:80]})") from None


def read_runs(path: Path) -> list[ErrorRun]:
    """The runs in one file."""
    table = read_table(path)
    column = "error_mps2" if "error_mps2" in table else "error_bin" if "error_bin" in table else None
    if column is None:
        raise InputError(f"{path}: expected a column 'error_mps2' or 'error_bin', found {list(table.columns)[:12]}")
    values = pd.to_numeric(table[column], errors="coerce")
    bad = values.isna() & table[column].notna()
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        raise InputError(f"{path}: '{column}' row {row + 1}: expected a number, got {table[column].iloc[row]!r}")
    if column == "error_bin":
        finite = values.dropna()
        if not np.all(finite == np.round(finite)) or (finite < 0).any():
            raise InputError(f"{path}: 'error_bin': expected bin indices (integers >= 0)")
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
