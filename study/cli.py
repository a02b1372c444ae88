"""The ``driverloop`` command line: one entry point, one subcommand per job.

Exit statuses: 0 for success, 2 for bad input (a one-line message, no traceback),
1 for an internal failure (set ``DRIVERLOOP_DEBUG=1`` for the traceback).
"""

import argparse
import os
import sys
import traceback

from sim import software_version
from study import simulate
from study.errors import InputError

SUBCOMMANDS = (simulate,)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="driverloop",
        description="Human-in-the-loop eco-driving studies: SPaT/V2V speed advice, driver-error models, SMPC.")
    parser.add_argument("--version", action="version", version=f"driverloop {software_version()}")
    subparsers = parser.add_subparsers(title="commands", metavar="COMMAND", required=True)
    for module in SUBCOMMANDS:
        module.add_parser(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except InputError as exc:
        print(f"driverloop: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("driverloop: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # an internal failure: one line, unless debugging
        if os.environ.get("DRIVERLOOP_DEBUG"):
            traceback.print_exc()
        print(f"driverloop: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
