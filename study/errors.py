"""The errors that the command line reports as bad input (exit 2) or as a signal (128 + N)."""

import contextlib
import signal
import threading


class InputError(Exception):
    """Bad input from the user: a file, a field or a flag. Its message is one line."""


class Terminated(BaseException):
    """A signal (SIGTERM, SIGHUP) asked the run to end.

    A ``BaseException``, like ``KeyboardInterrupt``, so that no ``except Exception``
    swallows it on the way out: every ``finally`` runs, children are ended and the run
    is marked aborted, and the command line exits with ``128 + signum``.
    """

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def exit_status(self) -> int:
        return 128 + self.signum


def raise_terminated(signum: int, frame) -> None:
    """A signal handler that turns SIGTERM (or SIGHUP) into :class:`Terminated`."""
    raise Terminated(signum)


ENDING_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


def end_on_signals() -> None:
    """Make SIGTERM and SIGHUP end this process as cleanly as Ctrl-C (SIGINT) does."""
    for signum in ENDING_SIGNALS:
        signal.signal(signum, raise_terminated)


def hold_ending_signals() -> None:
    """Ignore SIGTERM and SIGHUP from now on: for a command whose work is over.

    The interpreter's shutdown puts the default handlers back (not an ignored signal's),
    so a signal landing then killed the process with its own status, not the command's:
    a run that had finished whole exited as killed. Ignoring is the process's; blocking
    the signal, as this did first, is a thread's, and the signal still reached one of
    the threads that numpy's BLAS and Arrow start (``tests/test_analyze_holds.py`` on a
    loaded machine)."""
    for signum in ENDING_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)


@contextlib.contextmanager
def signals_deferred(signums=(signal.SIGINT, *ENDING_SIGNALS)):
    """Hold ``signums`` for the block's duration: one that came meanwhile is delivered as it ends.

    The handlers are swapped for one that notes the signal, and put back after; then each
    signal noted is raised once, in the order it came. Swapping the handlers is the
    process's, where a signal mask is a thread's and lets the signal reach another of its
    threads at once. Only the main thread may set handlers: elsewhere the block runs
    without deferring.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came: list[int] = []
    previous = {signum: signal.signal(signum, lambda number, frame: came.append(number)) for signum in signums}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)
        for signum in dict.fromkeys(came):
            signal.raise_signal(signum)


def shown(value: str) -> str:
    """A flag's value as a message quotes it: on one line, and cut short if long."""
    return repr(value if len(value) <= 40 else value[:40] + "...")


@contextlib.contextmanager
def interrupts_kept_from_children():
    """Start child processes inside this block with SIGINT blocked, which they keep.

    A Ctrl-C sent to the whole terminal group then reaches only this process, which ends
    its children itself: no child prints a KeyboardInterrupt traceback. The signal mask
    is inherited across fork and exec, and Python never unblocks SIGINT. Blocking, unlike
    ignoring, loses nothing here: a SIGINT that arrives while children are being started
    is delivered as soon as the block ends (or to another of this process's threads at
    once). Any thread may use it: the mask is the calling thread's.
    """
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
