"""The errors that the command line reports as bad input (exit 2) or as a signal (128 + N)."""

import contextlib
import signal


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
    """Keep SIGTERM and SIGHUP from this process from now on (they stay pending).

    For a command whose work is over: the interpreter's shutdown puts the default
    handlers back, so a signal landing then killed the process with its own status, not
    the command's (a run that had finished whole exited as killed)."""
    signal.pthread_sigmask(signal.SIG_BLOCK, set(ENDING_SIGNALS))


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
