"""The error that the command line reports as bad input (exit status 2)."""


class InputError(Exception):
    """Bad input from the user: a file, a field or a flag. Its message is one line."""
