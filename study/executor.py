"""Running independent episodes in parallel: a local process pool, or a Dask cluster.

Episodes are independent given their seeds, so a study is a map over tasks. Workers
build their own CasADi objects; only task descriptions and plain result records cross
process (or machine) boundaries, so the same seeds give the same numbers on either
executor. Results arrive as episodes finish.
"""

import multiprocessing
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import TypeVar

from tqdm import tqdm

from study.errors import InputError

Task = TypeVar("Task")
Result = TypeVar("Result")


def default_workers() -> int:
    """One worker per core."""
    return max(1, os.cpu_count() or 1)


def run_all(work: Callable[[Task], Result], tasks: Sequence[Task], workers: int,
            description: str, scheduler: str | None = None) -> Iterator[tuple[Task, Result]]:
    """Yield ``(task, work(task))`` as each finishes, with a progress bar on stderr.

    With ``scheduler`` (``tcp://host:port``) the tasks run on that Dask distributed
    cluster; otherwise on ``workers`` local processes (``1`` runs in this process, in order).
    """
    bar = tqdm(total=len(tasks), desc=description, unit="episode", file=sys.stderr, disable=None)
    try:
        if scheduler is not None:
            yield from _on_dask(work, tasks, scheduler, bar)
            return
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


def _on_dask(work, tasks, scheduler: str, bar) -> Iterator:
    try:
        from distributed import Client, as_completed as dask_completed
    except ImportError:
        raise InputError("--scheduler needs Dask distributed: pip install 'driverloop[dask]'") from None
    try:
        client = Client(scheduler, timeout=30)
    except (OSError, TimeoutError) as exc:
        raise InputError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    try:
        futures = {client.submit(work, task, pure=False): task for task in tasks}
        for future in dask_completed(futures):
            yield futures[future], future.result()
            bar.update(1)
    finally:
        client.close()
