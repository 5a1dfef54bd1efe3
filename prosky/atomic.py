"""Atomic file writes: write to a temporary file in the same folder, then rename over the target.

A symbolic link is followed (its target is replaced, the link stays), and a target that exists and is
no regular file or folder (a device such as /dev/null, a FIFO, a socket) is written in place, as
``open(path, "w")`` would: a rename would replace it with a plain file."""

from __future__ import annotations

import contextlib
import errno
import os
import re
import stat
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path


def write_target(path: str | Path) -> tuple[Path, bool]:
    """Where a write to `path` lands, and whether it goes there atomically: (its target with symbolic
    links followed, True) for a regular file or one not there yet; (`path` as given, False) for an
    existing special file, and for a name that reaches an open file through /proc/<pid>/fd/N
    (/dev/stdout, /dev/fd/N), both written in place."""
    try:
        opened = os.stat(path)  # what open(path) would reach
    except (FileNotFoundError, NotADirectoryError):
        return Path(os.path.realpath(path)), True  # a new file (a dangling link's target); the writer fails
    special = not (stat.S_ISREG(opened.st_mode) or stat.S_ISDIR(opened.st_mode))
    target = Path(os.path.realpath(path))
    if special or _through_a_descriptor(path) or not _same_file(opened, target):
        return Path(path), False  # (the last: a name no link leads from, as /dev/fd/N on BSD and macOS)
    return target, True


def _same_file(opened: os.stat_result, target: Path) -> bool:
    try:
        return os.path.samestat(opened, os.stat(target))
    except OSError:
        return False


#: A process's folder of open file descriptors, whose entries link to what each one has open.
_FD_FOLDER = re.compile(r"^/proc/[^/]+(/task/[^/]+)?/fd$")


def _through_a_descriptor(path: str | Path) -> bool:
    """Whether the links `path` follows pass through a /proc/<pid>/fd/N entry (which reaches the file an
    open descriptor holds, a file that a rename onto its name would replace under that descriptor)."""
    p = os.path.join(os.getcwd(), path)  # (not abspath: a `..` after a link is the link target's parent)
    for _ in range(40):  # (the kernel's own limit on the links a name may follow)
        head, name = os.path.split(p)
        head = os.path.realpath(head)
        if _FD_FOLDER.match(head):
            return True
        p = os.path.join(head, name)
        if not os.path.islink(p):
            return False
        p = os.path.join(head, os.readlink(p))
    return False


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
    if path.is_dir():  # (else the rename fails naming the temporary file)
        raise IsADirectoryError(errno.EISDIR, "is a folder, not a file", str(path))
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
