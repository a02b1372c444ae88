"""``python -m study.cli``: the ``driverloop`` command, for environments without its script."""

from study.cli import run

run()
