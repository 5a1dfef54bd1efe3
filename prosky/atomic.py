"""Atomic file writes: write to a temporary file in the same folder, then rename over the target.

A symbolic link is followed (its target is replaced, the link stays), and a target that exists and is
no regular file or folder (a device such as /dev/null, a FIFO, a socket) is written in place, as
``open(path, "w")`` would: a rename would replace it with a plain file."""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path


def write_target(path: str | Path) -> tuple[Path, bool]:
    """Where a write to `path` lands, and whether it goes there atomically: (its target, with symbolic
    links followed; False where that is an existing special file, written in place)."""
    target = Path(os.path.realpath(path))
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        return target, True
    return target, stat.S_ISREG(mode) or stat.S_ISDIR(mode)


@contextlib.contextmanager
def atomic_path(path: str | Path, keep_name: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside `path`; on success rename it over `path`, on error delete it.

    With `keep_name` the temporary file has `path`'s own name, inside a temporary folder beside it
    (for writers that record the file name inside the file, as `torch.jit.save` names its archive's
    root folder after it). A link is followed and a special file yielded as it is (module docstring)."""
    path, atomic = write_target(path)
    if not atomic:
        yield path
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    folder = None
    if keep_name:
        folder = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
        tmp = str(folder / path.name)
    else:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual permissions
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    finally:
        if folder is not None:
            with contextlib.suppress(OSError):
                folder.rmdir()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomic(path: str | Path, writer: Callable[[Path], None], keep_name: bool = False) -> Path:
    """Call writer(tmp_path) and move the result to `path` atomically (`keep_name`: see `atomic_path`)."""
    with atomic_path(path, keep_name) as tmp:
        writer(tmp)
    return Path(path)


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write a text file atomically."""
    return write_atomic(path, lambda p: p.write_text(text))
