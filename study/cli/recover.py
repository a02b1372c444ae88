"""``driverloop recover``: close the runs a crash left open (:func:`study.recording.recover.recover`)."""

import sys

from study.cli._outputs import path_argument
from study.cli._subcommand import add_subcommand
from study.errors import InputError
from study.recording.dataset import DESCRIPTION_FILE, PARTICIPANTS_FILE
from study.recording.phenotype import PHENOTYPE, restore_phenotype
from study.recording.recover import ORPHAN_ADVICE, recover


def add_parser(subparsers) -> None:
    p = add_subcommand(
        subparsers, "recover", help="close runs that a crash left unfinished, marked aborted",
        description="Drop the partial last line of each file of an interrupted run and mark its sidecar "
                    "'aborted', so that driverloop fit can read it. A run still being recorded (its "
                    "recorder holds the run's lock) is skipped and left untouched. Given a dataset's root, it "
                    "also writes the phenotype tables' rows of every run with questionnaire answers from them.",
        examples="examples:\n  driverloop recover lab-data/sub-P07/ses-1\n", run=run)
    p.add_argument("path", type=path_argument, help="a session folder (or any folder above it), or one run's file")


def run(args) -> int:
    if not args.path.exists():
        raise InputError(f"{args.path}: no such file or folder")
    result = recover(args.path)
    for sidecar in result.recovered:
        print(f"recovered {sidecar} (aborted)")
    for run in result.live:
        print(f"skipped live run {run.sidecar} (still being recorded by {run.recorded_by()})")
    for orphan in result.orphans:
        print(f"driverloop: warning: {orphan}: {ORPHAN_ADVICE}", file=sys.stderr)
    if not result.recovered and not result.live:
        print(f"{args.path}: no unfinished runs")
    if args.path.is_dir() and any((args.path / name).is_file() for name in (DESCRIPTION_FILE, PARTICIPANTS_FILE)):
        rows = restore_phenotype(args.path)
        if rows:
            print(f"wrote {rows} answered run(s) into {args.path / PHENOTYPE}")
    return 0
