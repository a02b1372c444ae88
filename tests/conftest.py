"""Test-wide settings: headless SDL and matplotlib, whatever the machine has."""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")

SLOWEST_FIRST = ("test_study_in_ci.py", "test_cohort.py", "test_followable_session.py", "test_mpc.py",
                 "test_bench_population.py",
                 "test_recording_holds.py", "test_lab_session.py", "test_analyze_holds.py", "test_bench_warm_start.py",
                 "test_fast_session.py", "test_lab_signals.py", "test_study_signals.py")
"""The test files that take longest (``pytest --durations``), started first: the two workers of
``pytest -n 2 --dist loadfile`` then finish together rather than one idling while the other
runs a long file last. The order of the tests is otherwise unchanged, and none depends on it."""


def pytest_collection_modifyitems(items):
    rank = {name: i for i, name in enumerate(SLOWEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
