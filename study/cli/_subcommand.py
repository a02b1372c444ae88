"""The convention every ``driverloop`` subcommand follows: a help line, a description and examples."""

import argparse


def add_subcommand(subparsers, name: str, help: str, description: str, examples: str, run) -> argparse.ArgumentParser:
    """A subcommand's parser, with its examples shown verbatim under ``--help``."""
    parser = subparsers.add_parser(name, help=help, description=description, epilog=examples,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.set_defaults(run=run)
    return parser
