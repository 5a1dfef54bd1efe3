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
    with open(path, "rb") as f:
        try:
            data = pickle.load(f)
        except Exception as e:
            if e.__traceback__ is not None and e.__traceback__.tb_next is not None:
                raise  # raised in Python code the file calls (a class's __setstate__): its own error
            # raised by the unpickler itself: no pickle, or a cut or damaged one
            raise ValueError(f"{os.fspath(path)} is not a prosky NEAT checkpoint ({FORMAT}): it is no pickle "
                             f"or is cut short or damaged ({e.__class__.__name__}: {e})") from e
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{os.fspath(path)} is not a prosky NEAT checkpoint ({FORMAT})")
    return data["population"]
