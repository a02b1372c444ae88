"""Writing a lab study's analysis: its tables, figures and report, and what is printed of it.

Every table is TSV with ``n/a`` for NaN (:func:`tsv_text`); every file is replaced
atomically (:mod:`sim.files`). ``--json`` prints :func:`json_document`, the summary
:func:`summary_lines` (docs/design.md §12).
"""

import math
from pathlib import Path

import numpy as np
import pandas as pd

from sim.files import write_text_atomically
from study.analysis.checks import Check, all_checks, flags, signed, weaknesses
from study.analysis.figures import draw_figures
from study.analysis.report import build_report

RESULTS = ("runs.tsv", "conditions.tsv", "contrasts.tsv", "pairs.tsv", "exclusions.tsv", "report.md")
"""The files ``analyze`` writes into ``--out`` (and ``figures/``); any of them there is an earlier result."""
FIGURES = "figures"



def write_analysis(study, analysis, out: Path, meta: dict, overwrite: bool) -> tuple[list[Path], list[Check]]:
    """Write every table, the figures and ``report.md`` of ``analysis`` into ``out``.

    The figures are drawn first: the tables and the report then mark a whole result.
    With ``overwrite``, an earlier analysis's figures this one did not draw are removed.

    Returns
    -------
    figures : list of Path
        The figures drawn.
    found : list of Check
        What weakens the result (:func:`study.analysis.checks.all_checks`), as the report says.
    """
    # runs and contrasts already begin with the contract's columns (RUN_COLUMNS, CONTRAST_COLUMNS)
    tables = {"runs.tsv": study.runs, "conditions.tsv": analysis.conditions, "contrasts.tsv": analysis.contrasts,
              "pairs.tsv": analysis.pairs, "exclusions.tsv": analysis.exclusions}
    figures = draw_figures(analysis, out / FIGURES)
    for name, frame in tables.items():
        write_text_atomically(out / name, tsv_text(frame))
    if overwrite:
        remove_stale_figures(out / FIGURES, figures)
    found = all_checks(analysis)
    write_text_atomically(out / "report.md", build_report(analysis, figures, meta, found))
    return figures, found


def tsv_text(frame: pd.DataFrame) -> str:
    """A table as TSV: NaN as ``n/a``, floats to 6 significant digits."""
    return frame.to_csv(sep="\t", index=False, na_rep="n/a", float_format="%.6g", lineterminator="\n")


def remove_stale_figures(folder: Path, written: list[Path]) -> None:
    """An earlier analysis's figures that this one did not draw (a participant no longer there)."""
    kept = {Path(p).resolve() for p in written}
    for path in [*folder.glob("*.png"), *folder.glob("*/*.png")]:
        if path.resolve() not in kept:
            path.unlink(missing_ok=True)


# -- what is printed -------------------------------------------------------------------
def json_value(value):
    """A value as strict JSON holds it: NaN and NA as null, numpy scalars as Python's."""
    if value is None or value is pd.NA or value is pd.NaT:
        return None
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (list, tuple)):
        return [json_value(v) for v in value]
    if isinstance(value, dict):
        return {str(k): json_value(v) for k, v in value.items()}
    if isinstance(value, Path):
        return str(value)
    return value


def records(frame: pd.DataFrame) -> list[dict]:
    """A table's rows as JSON objects (:func:`json_value` values)."""
    return [{str(k): json_value(v) for k, v in row.items()} for row in frame.astype(object).to_dict("records")]


def counts(analysis) -> dict:
    """How many runs, participants and runs of each status were read."""
    runs = analysis.study.runs
    status = runs["status"].value_counts()
    return {"runs": len(runs), "participants": int(runs["participant"].nunique()),
            **{s: int(status.get(s, 0)) for s in ("complete", "aborted", "running")},
            "recovered": int(runs["recovered"].sum()), "practice": int(runs["practice"].sum()),
            "pairs": len(analysis.pairs), "exclusions": len(analysis.exclusions)}


def json_document(analysis, out: Path, written: list[Path], figures: list[Path],
                  found: list[Check] | None = None) -> dict:
    """What ``--json`` prints: the folder and files written, counts, the conditions, contrasts
    (contract columns first) and exclusions, the reading's warnings, and what weakens the
    result from the report's own checks (:mod:`study.analysis.checks`): their numbers as
    ``flags`` (:func:`study.analysis.checks.flags`) and the flagged sentences as ``weaknesses``
    (:func:`study.analysis.checks.weaknesses`); ``found`` is :func:`~study.analysis.checks.all_checks`
    of ``analysis``, run if None."""
    found = all_checks(analysis) if found is None else found
    return {"out": str(out), "files": [str(p) for p in written], "figures": [str(p) for p in figures],
            "counts": counts(analysis), "conditions": records(analysis.conditions),
            "contrasts": records(analysis.contrasts),
            "exclusions": records(analysis.exclusions), "warnings": list(analysis.study.warnings),
            "flags": json_value(flags(found)), "weaknesses": weaknesses(analysis, found)}


def summary_lines(analysis, written: list[Path], figures: list[Path]) -> list[str]:
    """The contrast table and the paths written."""
    c = counts(analysis)
    lines = [f"{c['runs']} run{'s' * (c['runs'] != 1)} of {c['participants']} participant"
             f"{'s' * (c['participants'] != 1)} ({c['complete']} complete, {c['aborted']} "
             f"aborted, {c['running']} running; {c['recovered']} recovered) under {analysis.study.root}", "",
             f"{'contrast':<28} {'method':<14} {'estimate_mpg':>12} {'95% interval':>20} {'n':>4}"]
    for row in analysis.contrasts.to_dict("records"):
        interval = f"[{signed(row['ci_low'])}, {signed(row['ci_high'])}]"
        n = json_value(row["n_participants"])
        lines.append(f"{row['contrast']:<28} {row['method']:<14} {signed(row['estimate_mpg']):>12} {interval:>20} "
                     f"{'n/a' if n is None else n:>4}")
    lines += ["", "wrote " + ", ".join(str(p) for p in written)
              + f" and {len(figures)} figure{'s' * (len(figures) != 1)} in {written[0].parent / FIGURES}"]
    return lines
