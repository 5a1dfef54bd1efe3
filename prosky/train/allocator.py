"""glibc's allocator told to keep the memory a training process frees, so large populations stop paying
page faults for fresh memory every generation.

Each generation plans and loads every genome into new numpy arrays of a few MB (at 500 genomes and
more) and frees them again. By default glibc serves a block above its mmap threshold (128 KB, raised
up to 32 MB as such blocks are freed) with a fresh ``mmap`` and unmaps it on ``free``, and it trims the
heap's top once more than its trim threshold (likewise) is free, so the next generation faults every
page in again: on this project's 2-core VM that made the load 1.25-1.35x slower than with the
memory kept, at 500 and 5,000 genomes (`benchmarks/bench_scale.py --malloc keep` against `--malloc
default`; benchmarks/MEASUREMENTS.md, "glibc keeps freed memory"). The process keeps its peak heap
resident: the same peak RSS in those runs (with 5,000 genomes), 5% more with 500 genomes alone.
"""

from __future__ import annotations

import ctypes
import os
import sys

#: mallopt parameters, from glibc's malloc.h.
M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3

#: (mallopt parameter, value, the environment variable through which a user sets it instead): blocks of
#: up to 1 GiB come from the heap, the heap is trimmed only when 1 GiB at its top is free, and it grows
#: 256 MiB at a time.
SETTINGS = (
    (M_MMAP_THRESHOLD, 1 << 30, "MALLOC_MMAP_THRESHOLD_"),
    (M_TRIM_THRESHOLD, 1 << 30, "MALLOC_TRIM_THRESHOLD_"),
    (M_TOP_PAD, 256 << 20, "MALLOC_TOP_PAD_"),
)

#: Set to 0 to leave the allocator as it is (`keep_freed_memory` then does nothing).
ENV_SWITCH = "PROSKY_KEEP_FREED_MEMORY"


def _glibc() -> ctypes.CDLL | None:
    """This process's C library if it is glibc (whose ``mallopt`` these settings are for), else None."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(None)
        libc.gnu_get_libc_version  # noqa: B018 (present in glibc only, not in musl)
        return libc
    except (OSError, AttributeError):
        return None


def keep_freed_memory() -> list[str]:
    """Apply `SETTINGS` to this process's glibc allocator (and so to the workers it forks later).

    A setting whose environment variable the user set (or every setting, where ``GLIBC_TUNABLES`` names
    a malloc tunable) is left to the user; ``PROSKY_KEEP_FREED_MEMORY=0`` turns the whole thing off.
    Returns the environment-variable names of the settings applied (empty off glibc, or when off).
    Calling it again re-applies the same values.
    """
    if os.environ.get(ENV_SWITCH, "1").strip() == "0":
        return []
    libc = _glibc()
    if libc is None or "glibc.malloc." in os.environ.get("GLIBC_TUNABLES", ""):
        return []
    applied = []
    for param, value, env in SETTINGS:
        if env not in os.environ and libc.mallopt(ctypes.c_int(param), ctypes.c_int(value)) == 1:
            applied.append(env)
    return applied
