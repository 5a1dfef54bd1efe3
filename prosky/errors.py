"""The errors that mean "the caller gave a bad argument", apart from the library's own faults."""

from __future__ import annotations


class ArgumentError(ValueError):
    """A value given for a named argument breaks a rule.

    The message begins with the argument's name and a colon (``--resume: ...``, ``champion: ...``); the
    `prosky` command prints it as ``prosky: error: argument ...`` and exits with status 2. Any other
    ValueError raised while a command runs is a fault of the library, which the command does not
    disguise as a bad argument (it ends with the traceback).
    """


class MissingFileError(ArgumentError, FileNotFoundError):
    """A file a named argument points to is not there (also a FileNotFoundError)."""


def check_count(name: str, value: object, low: int = 1, or_none: bool = False) -> None:
    """A ValueError "NAME: must be an integer >= LOW[ or None], got VALUE" unless ``value`` is an int (not a
    bool) of at least ``low``, or None where ``or_none``."""
    if or_none and value is None:
        return
    if not isinstance(value, int) or isinstance(value, bool) or value < low:
        raise ValueError(f"{name}: must be an integer >= {low}{' or None' if or_none else ''}, got {value!r}")
