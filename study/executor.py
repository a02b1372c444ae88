"""Running independent tasks in parallel: a local process pool, or a Dask cluster.

Episodes (and a cohort's participants) are independent given their seeds, so a study is
a map over tasks. Workers build their own CasADi objects; only task descriptions and what
the tasks produced cross process (or machine) boundaries, so the same seeds give the same
numbers on either executor, and the workers need no disk shared with the client. Results
arrive as tasks finish.

An interruption (Ctrl-C, SIGTERM, or the caller stopping early) cancels the tasks not
yet started and ends the worker processes before it propagates, so that no worker goes
on running after the command has ended.
"""

import contextlib
import multiprocessing
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import TypeVar

from tqdm import tqdm

from study.errors import InputError, interrupts_kept_from_children
from study.scheduler import CONNECT_TIMEOUT_S, checked_scheduler, probe_scheduler

Task = TypeVar("Task")
Result = TypeVar("Result")

MAX_WORKERS = 256
"""The most local worker processes a command accepts (``--workers``)."""
def default_workers() -> int:
    """One worker per core."""
    return max(1, os.cpu_count() or 1)


def checked_workers(workers: int) -> int:
    """``workers`` if it is between 1 and :data:`MAX_WORKERS`, else an :class:`InputError`."""
    if not 1 <= workers <= MAX_WORKERS:
        raise InputError(f"--workers: expected an integer from 1 to {MAX_WORKERS}, got {workers}")
    return workers


def check_reachable(scheduler: str) -> None:
    """Connect to the Dask scheduler at ``scheduler`` and let go: an :class:`InputError` if it
    does not answer within :data:`CONNECT_TIMEOUT_S`, for commands that must not write
    anything before they know their cluster is there."""
    with contextlib.closing(_client(scheduler)):
        pass


def run_all(work: Callable[[Task], Result], tasks: Sequence[Task], workers: int,
            description: str, scheduler: str | None = None, unit: str = "episode") -> Iterator[tuple[Task, Result]]:
    """Yield ``(task, work(task))`` as each finishes, with a progress bar on stderr.

    With ``scheduler`` (``tcp://host:port``) the tasks run on that Dask distributed
    cluster; otherwise on ``workers`` local processes (``1`` runs in this process, in
    order). Close the iterator (``contextlib.closing``) when stopping early: that
    cancels the remaining tasks and ends the workers, as an exception inside does.
    """
    bar = tqdm(total=len(tasks), desc=description, unit=unit, file=sys.stderr, disable=None)
    try:
        if scheduler is not None:
            yield from _on_dask(work, tasks, scheduler, bar)
        elif workers <= 1 or len(tasks) <= 1:
            for task in tasks:
                yield task, work(task)
                bar.update(1)
        else:
            yield from _on_pool(work, tasks, min(workers, len(tasks)), bar)
    finally:
        bar.close()


def _on_pool(work, tasks, workers: int, bar) -> Iterator:
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context)
    try:
        with interrupts_kept_from_children():  # the pool starts its workers as tasks are submitted
            futures = {pool.submit(work, task): task for task in tasks}
        for future in as_completed(futures):
            yield futures[future], future.result()
            bar.update(1)
    except BaseException:  # an error, a signal, or the caller closing us: end the workers now
        _end_workers(pool)
        raise
    pool.shutdown(wait=True)


def _end_workers(pool: ProcessPoolExecutor) -> None:
    """Cancel the pool's pending tasks and end its worker processes (SIGTERM, then SIGKILL)."""
    # ProcessPoolExecutor has no public way to end running workers before Python 3.14
    # (terminate_workers); its process table is the only handle on them.
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=5)
        if process.is_alive():
            process.kill()
            process.join(timeout=5)


def _on_dask(work, tasks, scheduler: str, bar) -> Iterator:
    client = _client(scheduler)  # first: it says so in one line if Dask is missing
    from distributed import as_completed as dask_completed

    futures = {}
    try:
        futures = {client.submit(work, task, pure=False): task for task in tasks}
        for future in dask_completed(futures):
            yield futures[future], future.result()
            bar.update(1)
    except BaseException:  # cancel what has not run, so the cluster does not go on with it
        client.cancel(list(futures), force=True)
        raise
    finally:
        client.close()


def _client(scheduler: str):
    """A Dask client connected to ``scheduler`` (InputError if Dask is missing, or no Dask
    scheduler answers there: :func:`study.scheduler.probe_scheduler` first)."""
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler needs Dask distributed: pip install 'driverloop[dask]'") from None
    probe_scheduler(checked_scheduler(scheduler))
    try:
        return Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:  # refused, timed out, or not Dask's messages
        reason = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise InputError(f"--scheduler {scheduler}: cannot connect ({reason}); nothing was run") from None
