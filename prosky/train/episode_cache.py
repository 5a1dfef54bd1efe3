"""Compiled episodes kept on disk as AOTInductor packages, so that a later process skips torch.compile.

A compiled CPU episode (`EpisodeRunner`: one `torch.while_loop`, its loop in C++) costs every process
some 5-6 s before its first generation even when inductor's cache holds it: importing dynamo and
inductor, dynamo's trace and the cache lookup. The same rollout exported with `torch.export` and compiled
by AOTInductor loads in a few milliseconds through torch's C++ package loader, imports neither, and runs
the episode about 6% faster (`python benchmarks/bench_aoti.py`: 7.98 against 8.53 ms at pop 50, this
module's import and the load 7.9 ms, the outputs bit for bit the same). Building a package takes longer
than torch.compile (14.3 s here, after torch.compile had filled inductor's cache), so a process never
waits for one: where no package exists it compiles with torch.compile as before, and when it exits it
starts a builder, a separate low-priority Python process (`BUILDER`; one at a time in a cache folder),
which writes the packages it asked for, for the next process; if a build fails, a `.failed` file beside
its package says why and no later process tries that key again.

A package's name is a digest of everything its code depends on: the torch version, the source of every
prosky module, the CPU (its code is compiled for this one's instruction set), torch's thread count, the
scenario (every field), the user layouts (their clusters follow from them), the shapes and dtypes of the
carried state and the genomes' tensors, the population's spec, the steps per call and per iteration,
and inductor's options. The cache folder is `$PROSKY_EPISODE_CACHE` (`0` turns the cache off), else
`$XDG_CACHE_HOME/prosky/episodes`, else `~/.cache/prosky/episodes`; a folder that cannot be made turns it
off. Packages are written to a temporary name and renamed, so a reader sees a whole one or none.
"""

from __future__ import annotations

import atexit
import dataclasses
import functools
import hashlib
import json
import os
import platform
import subprocess
import sys
import time
import traceback
from pathlib import Path

import torch

#: The environment variable that moves the cache folder, or turns the cache off with "0".
ENV_VAR = "PROSKY_EPISODE_CACHE"
#: A builder's lock older than this (seconds) is taken for a builder that died.
STALE_LOCK_S = 30 * 60
SUFFIX = ".pt2"
#: The builder process: at the lowest priority before it imports anything, then this module's `_main`.
BUILDER = ("import os, sys; os.nice(19); from prosky.train.episode_cache import _main; "
           "sys.exit(min(_main(*sys.argv[1:]), 1))")
ROOT = Path(__file__).resolve().parents[1]  # the prosky package


def supported() -> bool:
    """Whether this torch can load AOTInductor packages without importing inductor, on Linux (where the
    builders' locks and detached processes were tried)."""
    aoti = getattr(torch._C, "_aoti", None)
    return sys.platform.startswith("linux") and hasattr(aoti, "AOTIModelPackageLoader")


def cache_dir() -> Path | None:
    """The cache folder, created if missing; None where the cache is off or the folder cannot be made."""
    value = os.environ.get(ENV_VAR)
    if value == "0" or not supported():
        return None
    if value:
        folder = Path(value)
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        folder = Path(base) / "prosky" / "episodes"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return folder if os.access(folder, os.W_OK | os.X_OK) else None


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """A digest of every prosky module's source: any change to the code makes new packages."""
    h = hashlib.sha256()
    for path in sorted(ROOT.rglob("*.py")):
        h.update(str(path.relative_to(ROOT)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def machine_digest() -> str:
    """The CPU's model and instruction-set flags (packages hold code compiled for them)."""
    text = platform.machine() + platform.processor()
    try:
        with open("/proc/cpuinfo") as f:
            lines = [ln for ln in f if ln.startswith(("model name", "flags"))]
        text += "".join(sorted(set(lines)))
    except OSError:
        pass
    return hashlib.sha256(text.encode()).hexdigest()


@dataclasses.dataclass
class BuildRequest:
    """What a builder needs to trace the same episode again: the env's making, the runner's shape and
    the example tensors (the genomes' loaded parameters)."""

    scenario: object
    users: torch.Tensor
    dtype: torch.dtype
    num_envs: int
    envs_per_genome: int
    chunk: int
    unroll: int
    spec: object
    params: tuple
    options: dict
    threads: int

    def key(self) -> str:
        """The package's name: a digest of everything its code depends on (the clusters follow from
        the users and the scenario, and the code that derives them is in the code digest)."""
        parts = {"torch": torch.__version__, "code": code_digest(), "machine": machine_digest(),
                 "threads": self.threads, "scenario": repr(self.scenario), "dtype": str(self.dtype),
                 "num_envs": self.num_envs, "envs_per_genome": self.envs_per_genome, "chunk": self.chunk,
                 "unroll": self.unroll, "spec": repr(self.spec),
                 "params": [(list(t.shape), str(t.dtype)) for t in self.params],
                 "users": [list(self.users.shape), str(self.users.dtype)],
                 "options": repr(sorted(self.options.items()))}
        h = hashlib.sha256(json.dumps(parts, sort_keys=True).encode())
        h.update(self.users.contiguous().numpy().tobytes())
        return h.hexdigest()[:32]


class _Rollout(torch.nn.Module):
    """A runner's rollout function over flat tensors, as torch.export takes it."""

    def __init__(self, fn) -> None:
        super().__init__()
        self.fn = fn

    def forward(self, state, alpha, obs, total_r, total_se, *params):
        from ..neat.batched_population import PopulationParams

        return self.fn(state, alpha, obs, total_r, total_se, PopulationParams(*params))


def build(request: BuildRequest, path: Path) -> Path:
    """Export the request's episode and compile it into an AOTInductor package at `path` (written to a
    temporary name in the same folder, then renamed)."""
    from ..sim import UavNomaEnv
    from .episode_runner import EpisodeRunner

    torch.set_num_threads(request.threads)
    env = UavNomaEnv(request.scenario, num_envs=request.num_envs, dtype=request.dtype, users=request.users)
    obs, _ = env.reset()
    runner = EpisodeRunner(env, request.envs_per_genome, True, request.chunk, request.unroll, True,
                           request.options)
    step, state, alpha = env.functional()
    zeros = torch.zeros(env.num_envs, dtype=env.dtype)
    example = (state, alpha, obs, zeros, zeros.clone(), *request.params)
    with torch.no_grad():
        exported = torch.export.export(_Rollout(runner.rollout_fn(step, request.spec)), example, strict=False)
    from torch._inductor import aoti_compile_and_package  # the builder's: a loading process needs none

    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{SUFFIX}")  # the packager wants the suffix
    try:
        aoti_compile_and_package(exported, package_path=str(tmp), inductor_configs=dict(request.options))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def load(path: Path):
    """The package's loader (`run(list of tensors) -> list of tensors`), or None if it cannot be loaded
    (then the file is removed, so that a builder makes it again)."""
    try:
        return torch._C._aoti.AOTIModelPackageLoader(str(path), "model", False, 1, -1)
    except Exception:  # a damaged or foreign file: torch.compile serves this process
        path.unlink(missing_ok=True)
        return None


def _lock(folder: Path, key: str) -> Path | None:
    """The builder's lock for `key`, taken (created exclusively), or None if a live builder holds it."""
    lock = folder / f"{key}.lock"
    for _ in range(2):
        try:
            os.close(os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644))
            return lock
        except FileExistsError:
            try:
                if time.time() - lock.stat().st_mtime < STALE_LOCK_S:
                    return None
                lock.unlink()  # its builder died: take it over
            except FileNotFoundError:
                pass
        except OSError:
            return None
    return None


def _building(folder: Path) -> bool:
    """Whether a live builder (a lock younger than `STALE_LOCK_S`) works in `folder`."""
    now = time.time()
    for lock in folder.glob("*.lock"):
        try:
            if now - lock.stat().st_mtime < STALE_LOCK_S:
                return True
        except FileNotFoundError:  # its builder just finished
            pass
    return False


#: Builds asked for by this process: (folder, key) -> request, started when it exits.
_pending: dict[tuple[Path, str], BuildRequest] = {}


def request_build(request: BuildRequest, folder: Path, key: str) -> bool:
    """Ask for `key`'s package to be built when this process exits, unless it exists or an earlier build
    of it failed; True if asked. At exit nothing of this process runs any more, so the builder never
    slows its episodes (one beside the quick start's run, on this 2-core VM: 30.9 s against 26.6 s
    without it, ad hoc); the episodes of a process started while it builds share the CPU with it."""
    if (folder / f"{key}.failed").exists() or (folder / f"{key}{SUFFIX}").exists():
        return False
    if not _pending:
        atexit.register(start_pending)
    _pending[(folder, key)] = request
    return True


def start_pending() -> list[Path]:
    """Start one builder process for the builds asked for (each folder's, one at a time, one after the
    other) unless a builder works in that folder already; the job files it was given. Run at exit."""
    jobs: dict[Path, list[Path]] = {}
    for (folder, key), request in list(_pending.items()):
        del _pending[(folder, key)]
        if folder not in jobs and _building(folder):  # another process's builder: a later exit asks again
            continue
        if (folder / f"{key}{SUFFIX}").exists() or _lock(folder, key) is None:
            continue
        job = folder / f"{key}.request"
        try:
            torch.save({"request": request}, job)
        except Exception:  # a full disk, say: no build, torch.compile stays
            (folder / f"{key}.lock").unlink(missing_ok=True)
            job.unlink(missing_ok=True)
            continue
        jobs.setdefault(folder, []).append(job)
    for folder, paths in jobs.items():
        try:
            with open(folder / "builder.log", "wb") as log:  # the latest builder's output
                subprocess.Popen([sys.executable, "-c", BUILDER, *map(str, paths)],
                                 stdin=subprocess.DEVNULL, stdout=log, stderr=log, start_new_session=True,
                                 cwd=str(ROOT.parent), env=dict(os.environ, PYTHONPATH=_pythonpath()))
        except Exception:  # no builder: the locks and jobs go
            for job in paths:
                job.with_suffix(".lock").unlink(missing_ok=True)
                job.unlink(missing_ok=True)
    return [job for paths in jobs.values() for job in paths]


def _pythonpath() -> str:
    """This process's import path for prosky first, so that the builder imports the same code."""
    rest = os.environ.get("PYTHONPATH")
    return str(ROOT.parent) + (os.pathsep + rest if rest else "")


def _main(*jobs: str) -> int:
    """The builder process (`BUILDER`): build each requested package in turn, or record why not in a
    `.failed` file; always drop its lock. The number of builds that failed."""
    failed = 0
    for job in jobs:
        failed += _build_job(Path(job))
    return failed


def _build_job(job_path: Path) -> int:
    """One job of `_main`: 0 if its package was built, else 1."""
    folder, key = job_path.parent, job_path.name.removesuffix(".request")
    try:
        request: BuildRequest = torch.load(job_path, weights_only=False)["request"]  # our own file
        if request.key() != key:  # this builder imports other code than its parent ran
            raise RuntimeError("the request's key does not match this process's code")
        build(request, folder / f"{key}{SUFFIX}")
        return 0
    except Exception:
        tmp = folder / f".{key}.failed.{os.getpid()}"
        tmp.write_text(traceback.format_exc())
        os.replace(tmp, folder / f"{key}.failed")
        return 1
    finally:
        job_path.unlink(missing_ok=True)
        (folder / f"{key}.lock").unlink(missing_ok=True)
