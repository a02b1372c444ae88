"""Writing a lab study's analysis: its tables, figures and report, and what is printed of it.

Every table is TSV with ``n/a`` for NaN (:func:`tsv_text`). The whole result is written
beside ``--out`` and put in place at the end (:func:`publish`), with a manifest naming
every file it wrote, so that ``--overwrite`` replaces only an earlier analysis's files. ``--json`` prints :func:`json_document`, the summary
:func:`summary_lines` (docs/design.md §12). ``contrasts.tsv`` holds the mpg contrasts under
every fuel model and the questionnaires' (:func:`contrast_table`, ``measure`` telling them
apart); ``scales.tsv`` the questionnaires' condition means, header only without questionnaires.
"""

import contextlib
import json
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pandas as pd

from sim.files import write_json_atomically, write_text_atomically
from study.analysis.checks import Check, all_checks, flags, signed, weaknesses
from study.analysis.figures import draw_figures
from study.analysis.report import build_report
from study.errors import InputError, signals_deferred

RESULTS = ("runs.tsv", "conditions.tsv", "contrasts.tsv", "pairs.tsv", "exclusions.tsv", "scales.tsv", "report.md",
           "manifest.json")
"""The files ``analyze`` writes into ``--out`` (and ``figures/``); any of them there is an earlier result."""
FIGURES = "figures"
MANIFEST = "manifest.json"
"""The list of every file an analysis wrote (relative to ``--out``): what ``--overwrite`` replaces."""
LEGACY_FIGURES = ("figures/mpg_by_participant.png", "figures/condition_means.png", "figures/mpg_by_position.png",
                  "figures/q_hat/*.png")
"""What an analysis written before the manifest drew (its figures, by name)."""
STAGING = ".{name}.analyze-{pid}"
"""The temporary folder beside ``--out`` that an analysis is written into first."""


def write_analysis(study, analysis, out: Path, meta: dict) -> tuple[list[Path], list[Check]]:
    """Write every table, the figures, ``report.md`` and the manifest of ``analysis`` into ``out``.

    The whole result is written into a temporary folder beside ``out`` first and then
    put in place (:func:`publish`), so that an analysis interrupted while it writes
    leaves the earlier result, or none, never half of one.

    Returns
    -------
    figures : list of Path
        The figures drawn, in ``out``.
    found : list of Check
        What weakens the result (:func:`study.analysis.checks.all_checks`), as the report says.
    """
    # runs and contrasts already begin with the contract's columns (RUN_COLUMNS, CONTRAST_COLUMNS)
    tables = {"runs.tsv": study.runs, "conditions.tsv": analysis.conditions, "contrasts.tsv": contrast_table(analysis),
              "pairs.tsv": analysis.pairs, "exclusions.tsv": analysis.exclusions,
              "scales.tsv": analysis.scales.conditions}
    target = out.resolve()  # a linked --out: written beside where it leads, so that renames stay on its disk
    staging = _new_staging(target)
    try:
        figures = [out / p.relative_to(staging) for p in draw_figures(analysis, staging / FIGURES)]
        for name, frame in tables.items():
            write_text_atomically(staging / name, tsv_text(frame))
        found = all_checks(analysis)
        write_text_atomically(staging / "report.md", build_report(analysis, figures, meta, found))
        written = sorted(str(p.relative_to(staging)) for p in staging.rglob("*") if p.is_file())
        write_json_atomically(staging / MANIFEST, {"generated_by": "driverloop analyze",
                                                   "software_version": meta.get("software_version"),
                                                   "files": sorted([*written, MANIFEST])}, indent=2)
        publish(staging, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return figures, found


def contrast_table(analysis, fuel_models: bool = True) -> pd.DataFrame:
    """``contrasts.tsv``: the mpg contrasts, those under the other fuel models (unless not
    ``fuel_models``), then the questionnaires' (:mod:`study.analysis.scales`); ``measure`` tells them apart."""
    parts = [analysis.model_contrasts] if fuel_models else []
    parts = [f for f in (*parts, analysis.scales.contrasts) if len(f)]
    return pd.concat([analysis.contrasts, *parts], ignore_index=True) if parts else analysis.contrasts


def publish(staging: Path, out: Path) -> None:
    """Put the result in ``staging`` in place as ``out``, replacing only an earlier analysis's files.

    A missing ``out``, or an empty one beside which the result was staged, is replaced in
    one rename. Otherwise the earlier analysis's files (as its manifest names them; for
    an analysis older than the manifest, :data:`RESULTS` and :data:`LEGACY_FIGURES`) are
    moved aside and the new ones moved in, with SIGINT, SIGTERM and SIGHUP held until
    every rename is done; should one fail, those done are undone and the earlier result
    is kept. A researcher's own files in ``out`` are never touched.

    Raises
    ------
    InputError
        A file could not be put in place (the earlier result is kept).
    """
    with signals_deferred():
        beside = staging.parent != out
        if beside and out.is_dir() and not out.is_symlink() and not any(out.iterdir()):
            with contextlib.suppress(OSError):  # a mount point cannot be removed: moved into, below
                out.rmdir()
        if not out.exists():
            os.rename(staging, out)
            return
        aside = staging.with_name(staging.name + ".earlier")
        moved_aside, moved_in = [], []
        try:
            for relative in earlier_result(out):
                (aside / relative).parent.mkdir(parents=True, exist_ok=True)
                os.rename(out / relative, aside / relative)
                moved_aside.append(relative)
            for path in sorted(p for p in staging.rglob("*") if p.is_file()):
                relative = path.relative_to(staging)
                (out / relative).parent.mkdir(parents=True, exist_ok=True)
                os.replace(path, out / relative)
                moved_in.append(relative)
        except OSError as exc:
            for relative in moved_in:
                (out / relative).unlink(missing_ok=True)
            for relative in moved_aside:
                os.rename(aside / relative, out / relative)
            raise InputError(f"--out {out}: the analysis could not be put in place ({exc.strerror or exc}); "
                             "the earlier result is kept") from None
        finally:
            shutil.rmtree(aside, ignore_errors=True)
        for folder in (out / FIGURES / "q_hat", out / FIGURES):  # an earlier analysis's folders, if now empty
            with contextlib.suppress(OSError):
                folder.rmdir()


def earlier_result(out: Path) -> list[Path]:
    """The files of the analysis in ``out``, relative to it: its manifest's, else the older layout's."""
    manifest = out / MANIFEST
    try:
        listed = json.loads(manifest.read_text(encoding="utf-8"))["files"] if manifest.is_file() else None
    except (OSError, ValueError, KeyError, TypeError):
        listed = None
    if isinstance(listed, list) and all(isinstance(f, str) for f in listed):
        inside = [Path(f) for f in listed if not Path(f).is_absolute() and ".." not in Path(f).parts]
        return [f for f in inside if (out / f).is_file()]
    if not any((out / name).is_file() for name in RESULTS):
        return []  # not an analysis: nothing in it is ours
    names = [*RESULTS, *LEGACY_FIGURES]
    return sorted({p.relative_to(out) for name in names for p in out.glob(name) if p.is_file()})


def tsv_text(frame: pd.DataFrame) -> str:
    """A table as TSV: NaN as ``n/a``, floats to 6 significant digits."""
    return frame.to_csv(sep="\t", index=False, na_rep="n/a", float_format="%.6g", lineterminator="\n")


def _new_staging(out: Path) -> Path:
    """A new temporary folder for the result: beside ``out`` if that is on ``out``'s disk and
    writable (then it is put in place by one rename), else inside ``out``. The ones that
    analyses killed outright left there are removed."""
    parent = out.parent
    if out.is_dir():
        try:
            same_disk = os.stat(parent).st_dev == os.stat(out).st_dev
        except OSError:
            same_disk = False
        if not (same_disk and os.access(parent, os.W_OK | os.X_OK)):
            parent = out
    for folder in {out.parent, parent}:
        for stale in folder.glob(STAGING.format(name=out.name, pid="*")):
            pid = stale.name.rsplit("-", 1)[-1].split(".")[0]
            if pid.isdigit() and not _alive(int(pid)):
                shutil.rmtree(stale, ignore_errors=True)
    staging = parent / STAGING.format(name=out.name, pid=os.getpid())
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    return staging


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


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
    (contract columns first; the mpg rows, then the questionnaires', ``measure`` naming each),
    the questionnaires' condition means (``scales``, as ``scales.tsv``), exclusions, the
    reading's warnings, and what weakens the result from the report's own checks (:mod:`study.analysis.checks`): their numbers as
    ``flags`` (:func:`study.analysis.checks.flags`) and the flagged sentences as ``weaknesses``
    (:func:`study.analysis.checks.weaknesses`); ``found`` is :func:`~study.analysis.checks.all_checks`
    of ``analysis``, run if None."""
    found = all_checks(analysis) if found is None else found
    return {"out": str(out), "files": [str(p) for p in written], "figures": [str(p) for p in figures],
            "counts": counts(analysis), "conditions": records(analysis.conditions),
            "contrasts": records(contrast_table(analysis, fuel_models=False)),
            "fuel_model_contrasts": records(analysis.model_contrasts), "scales": records(analysis.scales.conditions),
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
    scales = analysis.scales.contrasts
    if len(scales):
        lines += ["", f"{'questionnaire measure':<25} {'contrast':<28} {'method':<10} {'estimate':>9} "
                      f"{'95% interval':>20} {'n':>4}"]
        for row in scales.to_dict("records"):
            interval = f"[{signed(row['ci_low'])}, {signed(row['ci_high'])}]"
            n = json_value(row["n_participants"])
            lines.append(f"{row['measure']:<25} {row['contrast']:<28} {row['method']:<10} {signed(row['estimate']):>9} "
                         f"{interval:>20} {'n/a' if n is None else n:>4}")
    lines += ["", "wrote " + ", ".join(str(p) for p in written)
              + f" and {len(figures)} figure{'s' * (len(figures) != 1)} in {written[0].parent / FIGURES}"]
    return lines
