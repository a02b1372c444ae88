"""Running studies: one package per role, around a small shared core (docs/design.md §2).

* The core, at this level: :mod:`~study.errors` (bad input and signals),
  :mod:`~study.names` (names and seeds that reach files), :mod:`~study.configfile`
  (TOML into frozen dataclasses), :mod:`~study.scenario` (a scenario's configuration),
  :mod:`~study.episodes` (one scenario run to its episode), :mod:`~study.statistics`
  (paired comparisons), :mod:`~study.figures` (shared plotting) and
  :mod:`~study.executor` (independent tasks on local processes or a Dask cluster).
* :mod:`study.headless`: many episodes with no person (``simulate``, ``reproduce``,
  ``sweep``, ``bench``).
* :mod:`study.recording`: the lab recording format, for its writer and its readers.
* :mod:`study.lab`: the live session at the HUD (``session``, ``calibrate``).
* :mod:`study.analysis`: a whole lab study analyzed (``analyze``).
* :mod:`study.cli`: the ``driverloop`` command line, one module per command.

Dependencies point from the command line down to the core; tests/test_architecture.py
checks the rooms' rules.
"""
