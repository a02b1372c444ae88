"""Running independent episodes in parallel on a local process pool.

Episodes are independent given their seeds, so a study is a map over tasks. Workers
are spawned (not forked) and build their own CasADi objects; only task descriptions
and plain result records cross process boundaries. Results arrive as episodes finish.
"""

import multiprocessing
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import TypeVar

from tqdm import tqdm

Task = TypeVar("Task")
Result = TypeVar("Result")


def default_workers() -> int:
    """One worker per core."""
    return max(1, os.cpu_count() or 1)


def run_all(work: Callable[[Task], Result], tasks: Sequence[Task], workers: int,
            description: str) -> Iterator[tuple[Task, Result]]:
    """Yield ``(task, work(task))`` as each finishes, with a progress bar on stderr.

    ``workers = 1`` runs in this process, in order.
    """
    bar = tqdm(total=len(tasks), desc=description, unit="episode", file=sys.stderr, disable=None)
    try:
        if workers <= 1:
            for task in tasks:
                yield task, work(task)
                bar.update(1)
            return
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = {pool.submit(work, task): task for task in tasks}
            for future in as_completed(futures):
                yield futures[future], future.result()
                bar.update(1)
    finally:
        bar.close()
