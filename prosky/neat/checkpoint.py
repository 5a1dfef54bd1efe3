"""Checkpoints: the whole Population state in one pickle, written atomically.

The file holds config, genomes, species, innovation tracker, counters and the RNG state (all in
one pickle, so shared references between species and genomes survive). Reporters are not
saved; add them again after ``Population.restore``. Only restore files you trust (pickle).
"""

from __future__ import annotations

import os
import pickle
import stat
from pathlib import Path
from typing import TYPE_CHECKING

from prosky.atomic import write_atomic

if TYPE_CHECKING:
    from prosky.neat.population import Population

FORMAT = "prosky.neat.checkpoint/1"


def save_checkpoint(population: Population, path: str | os.PathLike[str]) -> None:
    """Pickle ``population`` to a temp file in path's folder, fsync, then rename it onto path
    (`prosky.atomic`)."""
    path = os.fspath(path)
    if not path:
        raise ValueError("path: give the checkpoint a file name (got an empty path)")
    if os.path.isdir(path):
        raise IsADirectoryError(f"{path} is a folder; give the checkpoint a file name")

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            pickle.dump({"format": FORMAT, "population": population}, f, protocol=pickle.HIGHEST_PROTOCOL)
            f.flush()
            if stat.S_ISREG(os.fstat(f.fileno()).st_mode):  # (a FIFO or a device takes no fsync)
                os.fsync(f.fileno())

    write_atomic(path, write)


def load_checkpoint(path: str | os.PathLike[str]) -> Population:
    """The Population stored by ``save_checkpoint``."""
    with open(path, "rb") as f:  # (an error reading the file is the file system's, raised as it is)
        raw = f.read()
    try:
        data = pickle.loads(raw)
    except Exception as e:  # no pickle, a cut or damaged one, or objects that fail to rebuild
        raise ValueError(f"{os.fspath(path)} is not a prosky NEAT checkpoint ({FORMAT}) that can be "
                         f"restored: it is no pickle, is cut short or damaged, or holds objects that fail to "
                         f"rebuild ({e.__class__.__name__}: {e})") from e
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{os.fspath(path)} is not a prosky NEAT checkpoint ({FORMAT})")
    return data["population"]
