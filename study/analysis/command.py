"""``driverloop analyze``: every run of a lab study, compared across participants (docs/design.md §12).

The command only reads the recordings. It checks ``--out`` first, reads and analyzes the
whole study in memory, and writes only once everything is computed, so that bad input
(one line naming the file, exit 2) leaves nothing behind. Each file is replaced
atomically (:mod:`sim.files`).
"""

import json
import math
import shlex
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from sim import software_version
from sim.files import write_text_atomically
from study.analysis.figures import draw_figures
from study.analysis.checks import Check, all_checks, flags, signed, weaknesses
from study.analysis.report import build_report
from study.analysis.results import DEFAULT_CONTRASTS, analyze_study, parse_contrast
from study.analysis.runs import read_study
from study.errors import InputError
from study.outputs import output_folder, path_argument
from study.subcommand import add_subcommand

RESULTS = ("runs.tsv", "conditions.tsv", "contrasts.tsv", "pairs.tsv", "exclusions.tsv", "report.md")
"""The files ``analyze`` writes into ``--out`` (and ``figures/``); any of them there is an earlier result."""
FIGURES = "figures"

EXAMPLES = """examples:
  driverloop analyze lab-data --out lab-analysis
  driverloop analyze lab-data --out lab-analysis --contrast personalised-paper-smpc --overwrite
  driverloop analyze lab-data --out /tmp/analysis --contrast none-passive --json
"""


def add_parser(subparsers) -> None:
    """Register ``driverloop analyze`` (docs/design.md §12)."""
    p = add_subcommand(
        subparsers, "analyze", help="analyze a whole lab study: contrasts of conditions across participants",
        description="Read every run under a recordings root (sub-*/ses-*/, aborted and recovered runs included; "
                    "nothing is changed) and write runs.tsv, conditions.tsv, contrasts.tsv (paired t, BCa "
                    "bootstrap and mixed-model estimates of each contrast's mpg difference), pairs.tsv, "
                    "exclusions.tsv, report.md and figures/ into --out. Runs on different lights are never "
                    "paired; aborted and recovered runs are reported and left out of the pairing.",
        examples=EXAMPLES, run=run)
    p.add_argument("lab_dir", type=path_argument, metavar="LAB_DIR",
                   help="the recordings root (driverloop session --out), with sub-*/ses-*/ below it")
    p.add_argument("--out", type=path_argument, required=True, help="folder to write the analysis into")
    p.add_argument("--contrast", action="append", default=[], metavar="A-B",
                   help="another contrast, condition A minus condition B (e.g. personalised-paper-smpc); "
                        "repeatable; personalised-passive and paper-smpc-passive are always computed")
    p.add_argument("--overwrite", action="store_true", help="replace an earlier analysis in --out")
    p.add_argument("--json", action="store_true",
                   help="print one JSON document on stdout (conditions, contrasts, exclusions, warnings, flags) "
                        "instead of the summary")


def run(args) -> int:
    """Check ``--out``, read and analyze the study, then write every result; 0 on success.

    Raises
    ------
    InputError
        ``--out`` holds an earlier result (without ``--overwrite``) or lies inside the
        recordings, a recording is missing or malformed, or a ``--contrast`` names a
        condition the study lacks: nothing is written.
    """
    output_folder(args.out, "--out", results=RESULTS, overwrite=args.overwrite, create=False)
    root = Path(args.lab_dir)
    _check_apart(root, Path(args.out))
    study = read_study(root)
    known = sorted(set(study.runs["condition"].dropna()))
    contrasts = list(DEFAULT_CONTRASTS)
    for text in args.contrast:
        pair = tuple(parse_contrast(text, known))
        if pair not in contrasts:
            contrasts.append(pair)
    analysis = analyze_study(study, tuple(contrasts))
    out = output_folder(args.out, "--out", results=RESULTS, overwrite=args.overwrite)
    # runs and contrasts already begin with the contract's columns (RUN_COLUMNS, CONTRAST_COLUMNS)
    tables = {"runs.tsv": study.runs, "conditions.tsv": analysis.conditions, "contrasts.tsv": analysis.contrasts,
              "pairs.tsv": analysis.pairs, "exclusions.tsv": analysis.exclusions}
    figures = draw_figures(analysis, out / FIGURES)  # first: the tables and the report then mark a whole result
    for name, frame in tables.items():
        write_text_atomically(out / name, tsv_text(frame))
    if args.overwrite:
        _remove_stale_figures(out / FIGURES, figures)
    meta = {"root": str(root), "out": str(out), "software_version": software_version(),
            "command": command_line(args)}
    found = all_checks(analysis)
    write_text_atomically(out / "report.md", build_report(analysis, figures, meta, found))
    for line in study.warnings:
        print(f"driverloop: warning: {line}", file=sys.stderr)
    written = [out / name for name in RESULTS]
    if args.json:
        print(json.dumps(json_document(analysis, out, written, figures, found), allow_nan=False, indent=2))
    else:
        print("\n".join(summary_lines(analysis, written, figures)))
    return 0


def _check_apart(root: Path, out: Path) -> None:
    """``--out`` is neither the recordings root nor inside a participant's folder: analyze never writes there."""
    try:
        root_r, out_r = root.resolve(), out.resolve()
    except (OSError, RuntimeError):
        return
    inside = out_r == root_r or (out_r.is_relative_to(root_r) and out_r.relative_to(root_r).parts[0].startswith("sub-"))
    if inside:
        raise InputError(f"--out {out}: inside the recordings {root} (analyze never writes there); "
                         "choose another folder")


def command_line(args) -> str:
    """The command that made this analysis, quoted for a shell."""
    words = ["driverloop", "analyze", str(args.lab_dir), "--out", str(args.out)]
    for text in args.contrast:
        words += ["--contrast", text]
    words += ["--overwrite"] * args.overwrite + ["--json"] * args.json
    return shlex.join(words)


def tsv_text(frame: pd.DataFrame) -> str:
    """A table as TSV: NaN as ``n/a``, floats to 6 significant digits."""
    return frame.to_csv(sep="\t", index=False, na_rep="n/a", float_format="%.6g", lineterminator="\n")


def _remove_stale_figures(folder: Path, written: list[Path]) -> None:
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
