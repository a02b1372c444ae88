"""The ``driverloop`` command line: one entry point, one module per subcommand, named as it.

Each module holds only argument parsing, checks at the edge and printing; the work is
the library's (``study.headless``, ``study.lab``, ``study.analysis``, ...).

Exit statuses: 0 for success, 2 for bad input (a one-line message, no traceback),
1 for an internal failure (set ``DRIVERLOOP_DEBUG=1`` for the traceback), 130 after
SIGINT (Ctrl-C) and 143 after SIGTERM (128 + the signal's number).
"""

import argparse
import importlib
import os
import re
import sys
import traceback

from sim import software_version
from study.errors import InputError, Terminated, end_on_signals, hold_ending_signals


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line, like every other bad input (exit 2)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


COMMANDS = ("simulate", "reproduce", "sweep", "tree", "fit", "profile", "bench", "session", "cohort", "calibrate",
            "recover", "analyze")
"""Every subcommand, in the order ``driverloop --help`` lists them; each is the module
``study.cli.<name>``, with ``add_parser(subparsers)`` and ``run(args)``."""


def build_parser(commands: tuple[str, ...] = COMMANDS) -> argparse.ArgumentParser:
    """The parser of ``commands`` (importing their modules: CasADi, pandas, pygame and the rest).

    :func:`main` builds only the command it runs, so that ``driverloop recover`` does not
    import the planner; ``driverloop --help`` builds them all.
    """
    parser = OneLineParser(
        prog="driverloop",
        description="Human-in-the-loop eco-driving studies: SPaT/V2V speed advice, driver-error models, SMPC.")
    parser.add_argument("--version", action="version", version=f"driverloop {software_version()}")
    subparsers = parser.add_subparsers(title="commands", metavar="COMMAND", required=True)
    for name in commands:
        importlib.import_module(f"study.cli.{name}").add_parser(subparsers)
    return parser


NEGATIVE_LIST_OPTIONS = ("--bins",)
"""Options whose values may start with a minus sign (``--bins -0.3,-0.15,0,0.15,0.3``)."""


def joined_negative_values(argv: list[str]) -> list[str]:
    """``--bins -0.3,...`` as ``--bins=-0.3,...``, which argparse would read as an option."""
    out, i = [], 0
    while i < len(argv):
        if argv[i] in NEGATIVE_LIST_OPTIONS and i + 1 < len(argv) and re.match(r"-[\d.]", argv[i + 1]):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status.

    The signal handlers are installed first and the subcommands imported after, so that
    a signal during the imports (a second or two) also ends with one line.
    """
    end_on_signals()
    try:
        words = joined_negative_values(sys.argv[1:] if argv is None else list(argv))
        args = build_parser((words[0],) if words and words[0] in COMMANDS else COMMANDS).parse_args(words)
        return args.run(args)
    except InputError as exc:
        print(f"driverloop: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("driverloop: interrupted by SIGINT", file=sys.stderr)
        return 130
    except Terminated as exc:
        print(f"driverloop: terminated by {exc}", file=sys.stderr)
        return exc.exit_status
    except Exception as exc:  # an internal failure: one line, unless debugging
        if os.environ.get("DRIVERLOOP_DEBUG"):
            traceback.print_exc()
        print(f"driverloop: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1


def run() -> None:
    """The ``driverloop`` command: :func:`main`, then exit with its status, which a SIGTERM or
    SIGHUP arriving once the work is over no longer overrides (:func:`hold_ending_signals`)."""
    status = main()
    hold_ending_signals()
    sys.exit(status)


if __name__ == "__main__":
    run()
