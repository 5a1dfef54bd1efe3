"""A forked process that runs episodes of loaded genomes for the evaluator, on another CPU core."""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import traceback
import weakref

import numpy as np
import torch

from ..neat.batched_population import PopulationParams, PopulationSpec
from .episode_runner import EpisodeRunner

#: The start method: the child is a copy of the parent (its runner and env), so nothing is pickled or
#: imported at start; a compiled rollout the parent already holds comes along (after a failed worker is
#: replaced, say), otherwise the child compiles its own while the parent compiles.
START_METHOD = "fork"


def can_fork() -> bool:
    """Whether worker processes can start here: Linux (where forking a torch CPU process is supported),
    outside a daemonic process (a multiprocessing Pool's workers may not have children)."""
    return (sys.platform.startswith("linux") and START_METHOD in multiprocessing.get_all_start_methods()
            and not multiprocessing.current_process().daemon)


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity where the platform reports one)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


Job = tuple[tuple[np.ndarray, ...], PopulationSpec]


class WorkerError(RuntimeError):
    """A worker process died before returning its results, or its episodes raised (the child's traceback
    is in the message)."""


class EpisodeWorker:
    """A child process holding a copy of `runner`; `submit` jobs (loaded parameters as numpy arrays and
    their spec), then `collect` their (fitness, SE) while the parent runs its own blocks.

    Parameters travel as numpy arrays (pickled by value, about 6 KB a genome at 16 hidden slots):
    torch tensors sent through a pipe would be moved to shared memory first, which costs more than
    the copy. The child ends on `close` (or garbage collection), when the parent exits or is killed
    (it watches the parent's sentinel), or when the pipe closes; it ignores SIGINT, which a terminal
    sends the whole process group: the parent decides (it closes its workers when interrupted).
    """

    def __init__(self, runner: EpisodeRunner) -> None:
        ctx = multiprocessing.get_context(START_METHOD)
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, self._conn, runner), daemon=True,
                                 name="prosky-episodes")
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
        """(fitness, SE) of each submitted block, in order; raises WorkerError if the child failed."""
        if self._pending == 0:
            raise RuntimeError("EpisodeWorker.collect: nothing was submitted")
        self._pending -= 1
        try:
            status, payload = self._conn.recv()
        except (EOFError, OSError) as e:
            raise self._exited() from e
        if status != "ok":
            raise WorkerError(f"episode worker (pid {self._proc.pid}) failed:\n{payload}")
        return [(torch.from_numpy(f), torch.from_numpy(se)) for f, se in payload]

    def _exited(self) -> WorkerError:
        self._proc.join(1.0)
        return WorkerError(f"episode worker (pid {self._proc.pid}) exited with code {self._proc.exitcode} "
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
    for end in (proc.terminate, proc.kill):
        if not proc.is_alive():
            return
        end()
        proc.join(1.0)


def _serve(conn, parent_end, runner: EpisodeRunner) -> None:
    """The child's loop: one message of jobs per generation, one reply; None, a closed pipe or the
    parent's exit ends it."""
    parent_end.close()  # the fork's copy of the parent's end: else the pipe never reads as closed
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    torch.set_num_threads(1)
    parent = multiprocessing.parent_process()
    watched = [conn] + ([parent.sentinel] if parent is not None else [])
    try:
        _serve_jobs(conn, watched, runner)
    finally:  # a child's exit skips destructors: an episode package's loader must go before it
        runner.release()


def _serve_jobs(conn, watched, runner: EpisodeRunner) -> None:
    """`_serve`'s loop."""
    while True:
        if conn not in multiprocessing.connection.wait(watched):
            return  # the parent is gone
        try:
            jobs = conn.recv()
        except EOFError:
            return
        if jobs is None:
            return
        try:
            out = []
            for arrays, spec in jobs:
                # unpickled arrays point into the message's bytes, at some 16-byte offset; torch's
                # allocator aligns the copies to 64 bytes, as the parent's own buffers are
                params = PopulationParams(*(torch.from_numpy(a).clone() for a in arrays))
                fitness, se = runner.run(params, spec)
                out.append((fitness.numpy(), se.numpy()))
            conn.send(("ok", out))
        except Exception:  # reported to the parent, which raises it
            conn.send(("error", traceback.format_exc()))
