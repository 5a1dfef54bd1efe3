"""keep_freed_memory: glibc serves large blocks from the heap after it; the user's own settings win."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from prosky.train.allocator import ENV_SWITCH, SETTINGS, _glibc

pytestmark = pytest.mark.skipif(_glibc() is None or not hasattr(_glibc(), "mallinfo2"),
                                reason="needs glibc >= 2.33 (mallopt, mallinfo2)")

#: In a fresh interpreter: optionally keep_freed_memory(), then count the blocks glibc mmaps for one
#: 48 MiB allocation (mallinfo2's hblks before and after).
PROBE = r"""
import ctypes, json, sys
from prosky.train.allocator import keep_freed_memory
applied = keep_freed_memory() if sys.argv[1] == "keep" else []
libc = ctypes.CDLL(None)
class Info(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                                "fsmblks", "uordblks", "fordblks", "keepcost")]
libc.mallinfo2.restype = Info
libc.malloc.restype = ctypes.c_void_p
before = libc.mallinfo2().hblks
block = libc.malloc(ctypes.c_size_t(48 << 20))
after = libc.mallinfo2().hblks
libc.free(ctypes.c_void_p(block))
print(json.dumps({"applied": applied, "mmapped": after - before}))
"""


def probe(mode: str, **env: str) -> dict:
    """PROBE's result in a subprocess whose environment has no MALLOC_* settings, plus `env`."""
    base = {k: v for k, v in os.environ.items()
            if not k.startswith("MALLOC_") and k not in ("GLIBC_TUNABLES", ENV_SWITCH)}
    out = subprocess.run([sys.executable, "-c", PROBE, mode], env={**base, **env}, capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_large_blocks_come_from_the_heap_once_applied():
    assert probe("default") == {"applied": [], "mmapped": 1}  # glibc's default: a fresh mmap
    assert probe("keep") == {"applied": [env for _, _, env in SETTINGS], "mmapped": 0}


def test_the_switch_and_the_users_own_settings_win():
    assert probe("keep", **{ENV_SWITCH: "0"}) == {"applied": [], "mmapped": 1}
    res = probe("keep", MALLOC_TOP_PAD_="0")
    assert res["applied"] == ["MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_"] and res["mmapped"] == 0
    assert probe("keep", GLIBC_TUNABLES="glibc.malloc.trim_threshold=0") == {"applied": [], "mmapped": 1}
