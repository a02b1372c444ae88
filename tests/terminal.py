"""A command started as a person starts it from a terminal, whatever started the suite."""

import signal


def as_from_a_terminal() -> None:
    """For ``preexec_fn``: Ctrl-C (SIGINT) as a terminal gives it. A shell or CI runner that runs
    the suite in the background starts it with SIGINT ignored, which a child would inherit
    and keep (Python then installs no KeyboardInterrupt handler)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
