"""Errors for configuration values that break a model's invariants.

Configuration dataclasses check their own invariants in ``__post_init__`` and raise
:class:`InvalidField`; the file readers at the edge add the file name and the dotted
key path, so that the user sees one line naming the field and the expected form.
"""


class InvalidField(ValueError):
    """A configuration field holds a value outside its expected form.

    Parameters
    ----------
    field : str
        Name of the field (the reader prefixes the path of the enclosing table).
    expected : str
        The expected form, phrased to complete "expected ...".
    got : object, optional
        The offending value.
    """

    def __init__(self, field: str, expected: str, got: object = None):
        self.field = field
        self.expected = expected
        self.got = got
        super().__init__(f"{field}: expected {expected}" + ("" if got is None else f", got {got!r}"))


def require(condition: bool, field: str, expected: str, got: object = None) -> None:
    """Raise :class:`InvalidField` unless ``condition`` holds."""
    if not condition:
        raise InvalidField(field, expected, got)


def require_positive(config, *names: str) -> None:
    """Every named field of ``config`` is a number > 0."""
    for name in names:
        require(getattr(config, name) > 0, name, "a number > 0", getattr(config, name))


def require_non_negative(config, *names: str) -> None:
    """Every named field of ``config`` is a number >= 0."""
    for name in names:
        require(getattr(config, name) >= 0, name, "a number >= 0", getattr(config, name))
