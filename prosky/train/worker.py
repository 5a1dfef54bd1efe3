"""A forked process that runs episodes of loaded genomes for the evaluator, on another CPU core."""

from __future__ import annotations

import multiprocessing
import sys
import traceback
import weakref

import numpy as np
import torch

from ..neat.compile_population import PopulationParams, PopulationSpec
from .episode_runner import EpisodeRunner

#: The start method: the child is a copy of the parent (its runner, env and any compiled rollout), so
#: nothing is pickled or imported at start and the child may skip the compile the parent already did.
START_METHOD = "fork"


def can_fork() -> bool:
    """Whether worker processes can start here (Linux, where forking a torch CPU process is supported)."""
    return sys.platform.startswith("linux") and START_METHOD in multiprocessing.get_all_start_methods()


Job = tuple[tuple[np.ndarray, ...], PopulationSpec]


class EpisodeWorker:
    """A child process holding a copy of `runner`; `submit` jobs (loaded parameters as numpy arrays and
    their spec), then `collect` their (fitness, SE) while the parent runs its own blocks.

    Parameters travel as numpy arrays (pickled by value, about 6 KB a genome at 16 hidden slots):
    torch tensors sent through a pipe would be moved to shared memory first, which costs more than
    the copy. The child ends when the parent closes the pipe, calls `close`, or exits (daemon).
    """

    def __init__(self, runner: EpisodeRunner) -> None:
        ctx = multiprocessing.get_context(START_METHOD)
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, runner), daemon=True, name="prosky-episodes")
        self._proc.start()
        child.close()
        self._pending = 0
        self._finalizer = weakref.finalize(self, _stop, self._conn, self._proc)

    @property
    def pid(self) -> int | None:
        """The child's process id."""
        return self._proc.pid

    def submit(self, jobs: list[Job]) -> None:
        """Send one generation's blocks; the child starts on them at once."""
        try:
            self._conn.send(jobs)
        except OSError as e:  # the child is gone: nobody reads the pipe
            raise self._exited() from e
        self._pending += 1

    def collect(self) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """(fitness, SE) of each submitted block, in order; raises RuntimeError if the child failed."""
        if self._pending == 0:
            raise RuntimeError("EpisodeWorker.collect: nothing was submitted")
        self._pending -= 1
        try:
            status, payload = self._conn.recv()
        except (EOFError, OSError) as e:
            raise self._exited() from e
        if status != "ok":
            raise RuntimeError(f"episode worker (pid {self._proc.pid}) failed:\n{payload}")
        return [(torch.from_numpy(f), torch.from_numpy(se)) for f, se in payload]

    def _exited(self) -> RuntimeError:
        self._proc.join(1.0)
        return RuntimeError(f"episode worker (pid {self._proc.pid}) exited with code {self._proc.exitcode} "
                            "before returning its results")

    def close(self) -> None:
        """Stop the child (also done when this object is garbage-collected)."""
        self._finalizer()


def _stop(conn, proc) -> None:
    try:
        conn.send(None)
    except (OSError, ValueError):
        pass
    conn.close()
    proc.join(2.0)
    if proc.is_alive():
        proc.terminate()
        proc.join(1.0)


def _serve(conn, runner: EpisodeRunner) -> None:
    """The child's loop: one message of jobs per generation, one reply; None or a closed pipe ends it."""
    torch.set_num_threads(1)
    while True:
        try:
            jobs = conn.recv()
        except EOFError:
            return
        if jobs is None:
            return
        try:
            out = []
            for arrays, spec in jobs:
                params = PopulationParams(*(torch.from_numpy(a) for a in arrays))
                fitness, se = runner.run(params, spec)
                out.append((fitness.numpy(), se.numpy()))
            conn.send(("ok", out))
        except Exception:  # reported to the parent, which raises it
            conn.send(("error", traceback.format_exc()))
