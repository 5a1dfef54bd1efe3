"""Atomic writes: the target appears whole or not at all, and nothing temporary stays behind."""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import pytest
import torch

from prosky.atomic import write_atomic
from prosky.sim import presets
from prosky.train.champion import champion_meta, load_champion, save_module


@pytest.mark.parametrize("keep_name", [False, True])
def test_a_failed_write_leaves_nothing_and_keeps_the_old_file(tmp_path, keep_name):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")

    def fail(p):
        p.write_bytes(b"half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        write_atomic(target, fail, keep_name=keep_name)
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.bin"]
    write_atomic(target, lambda p: p.write_bytes(b"new"), keep_name=keep_name)
    assert target.read_bytes() == b"new" and [p.name for p in tmp_path.iterdir()] == ["out.bin"]


@pytest.mark.parametrize("keep_name", [False, True])
def test_a_folder_as_the_target_is_refused_naming_it(tmp_path, keep_name):
    """(The rename onto a folder failed naming the temporary file, which a caller would report.)"""
    folder = tmp_path / "runs"
    folder.mkdir()
    with pytest.raises(IsADirectoryError, match=f"is a folder, not a file: '{folder}'"):
        write_atomic(folder, lambda p: p.write_bytes(b"x"), keep_name=keep_name)
    assert [p.name for p in tmp_path.iterdir()] == ["runs"] and not list(folder.iterdir())


def test_champion_archive_is_named_after_its_file(tmp_path):
    scn = presets.reference_code()
    path = save_module(torch.nn.Linear(11, 32), tmp_path / "champion.pt", champion_meta(scn))
    roots = {name.split("/")[0] for name in zipfile.ZipFile(path).namelist()}
    assert roots == {"champion"}, roots
    assert [p.name for p in tmp_path.iterdir()] == ["champion.pt"]
    module, meta = load_champion(path)
    assert meta["actions"]["n_actions"] == 32 and module(torch.zeros(2, 11)).shape == (2, 32)


def test_a_link_is_followed_and_a_fifo_written_in_place(tmp_path):
    """A rename would replace a symbolic link, or a special file such as a FIFO or /dev/null, with a plain
    file: the link's target is replaced instead, and a special file is written as it is."""
    import os
    import stat
    import threading

    target = tmp_path / "real" / "out.json"
    target.parent.mkdir()
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    assert write_atomic(link, lambda p: p.write_text("new")) == link
    assert link.is_symlink() and target.read_text() == "new"
    assert sorted(p.name for p in target.parent.iterdir()) == ["out.json"]
    dangling = tmp_path / "dangling.json"  # a link to a file not there yet: the file is made there
    dangling.symlink_to(tmp_path / "real" / "later.json")
    write_atomic(dangling, lambda p: p.write_text("made"))
    assert dangling.is_symlink() and (tmp_path / "real" / "later.json").read_text() == "made"

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()))
    reader.start()
    write_atomic(fifo, lambda p: p.write_text("through the pipe"))
    reader.join(timeout=30)
    assert got == ["through the pipe"] and stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dangling.json", "link.json", "pipe", "real"]


@pytest.mark.skipif(not os.path.isdir("/proc/self/fd"), reason="Linux's /proc/<pid>/fd")
def test_names_that_reach_an_open_descriptor_are_written_in_place(tmp_path, monkeypatch):
    """/dev/stdout, /dev/fd/N and any link through /proc/<pid>/fd reach an open file, which a rename onto
    the name would replace under its descriptor; a `..` after a link is the link target's parent."""
    from prosky.atomic import write_target

    fd_file = tmp_path / "held.txt"
    with open(fd_file, "w") as held:
        name = f"/proc/self/fd/{held.fileno()}"
        assert write_target(name) == (Path(name), False)
        assert write_target(f"/dev/fd/{held.fileno()}") == (Path(f"/dev/fd/{held.fileno()}"), False)
        monkeypatch.chdir(tmp_path)
        (tmp_path / "info").symlink_to("/proc/self/fdinfo")
        assert write_target(f"info/../fd/{held.fileno()}") == (Path(f"info/../fd/{held.fileno()}"), False)
    assert write_target(fd_file) == (fd_file, True)  # the file itself, by its own name: atomic
