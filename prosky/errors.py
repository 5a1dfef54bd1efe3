"""The errors that mean "the caller gave a bad argument", apart from the library's own faults."""

from __future__ import annotations

import errno
from numbers import Real


class ArgumentError(ValueError):
    """A value given for a named argument breaks a rule.

    The message begins with the argument's name and a colon (``--resume: ...``, ``champion: ...``); the
    `prosky` command prints it as ``prosky: error: argument ...`` and exits with status 2. Any other
    ValueError raised while a command runs is a fault of the library, which the command does not
    disguise as a bad argument (it ends with the traceback).
    """


class StdoutError(OSError):
    """Writing to this process's stdout failed: a full disk under it, or its reader went away (EPIPE).
    Built from the OSError raised: ``StdoutError(e.errno, e.strerror)``."""


class MissingFileError(ArgumentError, FileNotFoundError):
    """A file a named argument points to is not there (also a FileNotFoundError)."""


#: Largest seed numpy's and torch's generators take (64 bits).
MAX_SEED = 2**63 - 1


def as_integer(value: object) -> int | None:
    """``value`` as an int where it is an integer (an int or a numpy integer scalar, not a bool, not an
    array or a tensor), else None."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return int(value)  # an int subclass (an IntEnum) as a plain int
    if type(value).__module__ == "numpy":  # numpy is loaded whenever one of its scalars exists
        import numpy as np

        return int(value) if isinstance(value, np.integer) else None
    return None


def as_float(value: object) -> float | None:
    """``value`` as a float where it is a real number (an int, a float, a numpy scalar; not a bool) within
    float's range, else None (an int such as 10**400 is past it)."""
    if not isinstance(value, Real) or isinstance(value, bool):
        return None
    try:
        return float(value)
    except OverflowError:
        return None


#: OSError numbers that are the disk's failure, not the fault of the file name an argument gave.
DISK_FAILURES = (errno.EIO, errno.ENOSPC, errno.EDQUOT)


def check_count(name: str, value: object, low: int = 1, or_none: bool = False) -> None:
    """A ValueError "NAME: must be an integer >= LOW[ or None], got VALUE" unless ``value`` is an integer
    (an int or a numpy integer, not a bool) of at least ``low``, or None where ``or_none``."""
    if or_none and value is None:
        return
    v = as_integer(value)
    if v is None or v < low:
        raise ValueError(f"{name}: must be an integer >= {low}{' or None' if or_none else ''}, got {value!r}")


def check_flag(name: str, value: object) -> None:
    """A ValueError "NAME: must be True or False, got VALUE" unless ``value`` is a bool (a string such as
    "off" would read as true)."""
    if not isinstance(value, bool):
        raise ValueError(f"{name}: must be True or False, got {value!r}")


def check_seed(name: str, value: object) -> None:
    """A ValueError naming ``name`` unless ``value`` is None or an integer in [0, MAX_SEED]."""
    v = as_integer(value)
    if value is not None and (v is None or not 0 <= v <= MAX_SEED):
        raise ValueError(f"{name}: must be None or an integer in [0, 2^63 - 1], got {value!r}")
