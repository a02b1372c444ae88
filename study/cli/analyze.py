"""``driverloop analyze``: every run of a lab study, compared across participants (docs/design.md §12).

The command only reads the recordings. It checks ``--out`` first, reads and analyzes the
whole study in memory, and writes only once everything is computed, so that bad input
(one line naming the file, exit 2) leaves nothing behind. Each file is replaced
atomically (:mod:`sim.files`).
"""

import json
import shlex
import sys
from pathlib import Path

from sim import software_version
from study.analysis.export import RESULTS, json_document, summary_lines, write_analysis
from study.analysis.results import CONTROL_CONTRASTS, DEFAULT_CONTRASTS, analyze_study, parse_contrast
from study.analysis.runs import read_study
from study.cli._outputs import output_folder, path_argument
from study.cli._subcommand import add_subcommand
from study.errors import InputError

MAX_POWER_EFFECT_MPG = 100.0
"""The largest effect ``--power-effect`` sizes a study for (mpg)."""

EXAMPLES = """examples:
  driverloop analyze lab-data --out lab-analysis
  driverloop analyze lab-data --out lab-analysis --contrast personalised-paper-smpc --overwrite
  driverloop analyze lab-data --out /tmp/analysis --contrast none-passive --json
  driverloop analyze lab-data --out lab-analysis --power-effect 2 --overwrite
"""


def add_parser(subparsers) -> None:
    """Register ``driverloop analyze`` (docs/design.md §12)."""
    p = add_subcommand(
        subparsers, "analyze", help="analyze a whole lab study: contrasts of conditions across participants",
        description="Read every run under a recordings root (sub-*/ses-*/, aborted and recovered runs included; "
                    "nothing is changed) and write runs.tsv, conditions.tsv, contrasts.tsv (paired t, BCa "
                    "bootstrap and mixed-model estimates of each contrast's mpg difference), pairs.tsv, "
                    "exclusions.tsv, report.md and figures/ into --out. Runs on different lights are never "
                    "paired; aborted and recovered runs are reported and left out of the pairing. A study with "
                    "questionnaires (phenotype/) also has each measure's contrasts in contrasts.tsv (paired t and "
                    "Wilcoxon; column measure) and its condition means in scales.tsv.",
        examples=EXAMPLES, run=run)
    p.add_argument("lab_dir", type=path_argument, metavar="LAB_DIR",
                   help="the recordings root (driverloop session --out), with sub-*/ses-*/ below it")
    p.add_argument("--out", type=path_argument, required=True, help="folder to write the analysis into")
    p.add_argument("--contrast", action="append", default=[], metavar="A-B",
                   help="another contrast, condition A minus condition B (e.g. personalised-paper-smpc); "
                        "repeatable; personalised-passive and paper-smpc-passive are always computed")
    p.add_argument("--overwrite", action="store_true", help="replace an earlier analysis in --out")
    p.add_argument("--power-effect", type=float, metavar="MPG",
                   help=f"also size the study for this difference: contrasts.tsv gains n_needed_80_at_effect, the "
                        f"participants each contrast needs to detect it at 80%% power (0 < MPG <= {MAX_POWER_EFFECT_MPG:g})")
    p.add_argument("--json", action="store_true",
                   help="print one JSON document on stdout (conditions, contrasts, exclusions, warnings, flags) "
                        "instead of the summary")


def run(args) -> int:
    """Check ``--out``, read and analyze the study, then write every result; 0 on success.

    Raises
    ------
    InputError
        ``--out`` holds an earlier result (without ``--overwrite``) or lies inside the
        recordings, a recording is missing or malformed (a phenotype table too: a changed
        answer, a wrong score), or a ``--contrast`` names a condition the study lacks:
        nothing is written.
    """
    if args.power_effect is not None and not 0 < args.power_effect <= MAX_POWER_EFFECT_MPG:
        raise InputError(f"--power-effect: expected a difference in (0, {MAX_POWER_EFFECT_MPG:g}] mpg, "
                         f"got {args.power_effect}")
    root = Path(args.lab_dir)
    _check_apart(root, Path(args.out))  # first: the check of --out below probes it by writing
    output_folder(args.out, "--out", results=RESULTS, overwrite=args.overwrite, create=False)
    study = read_study(root)
    known = sorted(set(study.runs["condition"].dropna()))
    contrasts = list(DEFAULT_CONTRASTS) + (list(CONTROL_CONTRASTS) if "none" in known else [])
    for text in args.contrast:
        pair = tuple(parse_contrast(text, known))
        if pair not in contrasts:
            contrasts.append(pair)
    analysis = analyze_study(study, tuple(contrasts), power_effect_mpg=args.power_effect)
    out = Path(args.out)
    output_folder(out.parent, "--out", create=True)  # the result is written beside --out, then put in place
    meta = {"root": str(root), "out": str(out), "software_version": software_version(),
            "command": command_line(args), "power_effect_mpg": args.power_effect}
    figures, found = write_analysis(study, analysis, out, meta)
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
    if args.power_effect is not None:
        words += ["--power-effect", f"{args.power_effect:g}"]
    words += ["--overwrite"] * args.overwrite + ["--json"] * args.json
    return shlex.join(words)
