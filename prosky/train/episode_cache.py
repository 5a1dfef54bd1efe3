"""Compiled episodes kept on disk as AOTInductor packages, so that a later process skips torch.compile.

A compiled CPU episode (`EpisodeRunner`: one `torch.while_loop`, its loop in C++) costs every process
some 5-6 s before its first generation even when inductor's cache holds it: importing dynamo and
inductor, dynamo's trace and the cache lookup. The same rollout exported with `torch.export` and compiled
by AOTInductor loads in a few milliseconds through torch's C++ package loader, imports neither, and runs
the episode 1-7% faster (`python benchmarks/bench_aoti.py`, medians at pop 50: 7.98 against 8.53 ms
at 1d65462, 7.29 against 7.53 at 0f75939; this module's import and the load 8-12 ms; the outputs bit for bit
the same). Building a package takes longer
than torch.compile (14.3 s here, after torch.compile had filled inductor's cache), so a process never
waits for one: where no package exists it compiles with torch.compile as before and asks for the
package (`request_build`; at most `MAX_PENDING` a process), and when it exits (a multiprocessing child
too, when it ends normally) it writes the requests into the cache folder and starts a builder, a
separate low-priority Python process (`BUILDER`), unless one works there already. A builder holds the
folder's lock (`flock`, which the kernel drops however it ends), so one works at a time (another ends at
once), and builds every request in the folder before it ends. A failed build leaves a `.failed` file
that says why (a builder that dies while it builds leaves one too); its key is tried again a day later
(`RETRY_FAILED_S`), or at once if that file is deleted.

A package's name is a digest of what prosky bakes into its code: the torch version, the source of every
prosky module (as this process imported it), the CPU (its code is compiled for this one's instruction
set), torch's thread count, the scenario (every field), the user layouts (their clusters follow from
them), the shapes and dtypes of the carried state and the genomes' tensors, the population's spec, the
steps per call and per iteration, and prosky's inductor options (not inductor settings a process changes
globally, nor the C++ compiler: the builder runs with torch's defaults). AOTInductor checks nothing of
its inputs, so a runner hands a package only contiguous tensors of the shapes and dtypes it was built for
(else torch.compile runs that episode). The cache folder is `$PROSKY_EPISODE_CACHE` (`0` turns the cache
off), else `$XDG_CACHE_HOME/prosky/episodes`, else `~/.cache/prosky/episodes`; packages go to its
subfolder for this torch, prosky source and CPU (`SETUP`), so setups that share it keep apart; a folder
that cannot be made or written turns the cache off. It grows by about 1.9 MB a package (every change to
prosky's source makes a new subfolder), and may be emptied at any time; each builder prunes it first
(`prune`): packages unused for 30 days, other setups' subfolders unused for 30 days, and all but the
3 most recently used of those idle for a day, where they hold nothing but the cache's own files (a
process marks the packages it runs as used when it loads them and hourly after). Packages are written to a
temporary name and renamed, so a reader sees a whole one or none; a file that is no zip archive is
removed (built again at the next exit), a package this process fails to load too, with a `.failed` file.
"""

from __future__ import annotations

import atexit
import dataclasses
import fcntl
import hashlib
import json
import multiprocessing.util
import os
import platform
import re
import subprocess
import sys
import time
import traceback
import zipfile
from pathlib import Path

import torch

#: The environment variable that moves the cache folder, or turns the cache off with "0".
ENV_VAR = "PROSKY_EPISODE_CACHE"
SUFFIX = ".pt2"
#: A failed build is tried again after this long (seconds; deleting its `.failed` file retries at once).
RETRY_FAILED_S = 24 * 3600
#: The folder's builder lock: held (flock) by the one builder at work there; the kernel drops it when
#: the builder ends, however it ends.
LOCK_NAME = "builder.lock"
LOG_NAME = "builder.log"
#: A package that no process loaded (nor a builder built) for this long is removed by the next builder in
#: its folder; so is another setup's whole subfolder unused for as long.
MAX_UNUSED_S = 30 * 24 * 3600
#: Besides its own, a builder keeps this many other setup subfolders of the cache folder, the most
#: recently used, and removes the rest once no process used them for `MIN_IDLE_S`: a working tree whose
#: every edit makes a new subfolder leaves a few behind, not one per edit, and no subfolder used within
#: `MIN_IDLE_S` is removed (a process marks the package it runs every `MARK_EVERY_S`; other machines
#: sharing the folder over NFS are kept out of a folder's builds only where its locks work).
KEEP_SETUPS = 3
MIN_IDLE_S = 24 * 3600
#: The names of the files this module writes in a setup's subfolder (keys are 32 hex digits, process ids
#: in the temporary names): pruning removes these and nothing else.
_OUR_FILE = re.compile(r"builder\.lock|builder\.log|\.?[0-9a-f]{32}"
                       r"(\.pt2|\.[0-9]+\.tmp\.pt2|\.request(\.[0-9]+)?|\.failed(\.[0-9]+)?)")
_SETUP_NAME = re.compile(r"[0-9a-f]{16}")
#: A setup subfolder a builder renamed to remove it (`_remove_setup`): `.SETUP.removing.PID`.
_REMOVING = re.compile(r"\.[0-9a-f]{16}\.removing\.[0-9]+")
ROOT = Path(__file__).resolve().parents[1]  # the prosky package
#: The builder process: at the lowest priority before it imports anything, then prosky from the parent's
#: own files (argv[1], the package's folder; not whatever prosky sys.path would find), then `_main`.
BUILDER = """import os, sys
os.nice(19)
import importlib.util
root = sys.argv[1]
spec = importlib.util.spec_from_file_location("prosky", os.path.join(root, "__init__.py"),
                                              submodule_search_locations=[root])
module = importlib.util.module_from_spec(spec)
sys.modules["prosky"] = module
spec.loader.exec_module(module)
from prosky.train.episode_cache import _main
sys.exit(min(_main(sys.argv[2]), 1))
"""


def supported() -> bool:
    """Whether this torch can load AOTInductor packages without importing inductor, on Linux (where the
    builder's file lock and detached process were tried)."""
    aoti = getattr(torch._C, "_aoti", None)
    return sys.platform.startswith("linux") and hasattr(aoti, "AOTIModelPackageLoader")


def cache_dir() -> Path | None:
    """This setup's cache folder (absolute), created if missing: `SETUP`'s subfolder of the cache's
    folder, so that checkouts, torch installs or machines sharing one never take up each other's
    requests. None where the cache is off or the folder cannot be made or written."""
    value = os.environ.get(ENV_VAR)
    if value == "0" or not supported():
        return None
    if value:
        folder = Path(value)
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        folder = Path(base) / "prosky" / "episodes"
    try:
        folder = folder.resolve() / SETUP
        folder.mkdir(parents=True, exist_ok=True)
    except (OSError, RuntimeError):
        return None
    return folder if os.access(folder, os.W_OK | os.X_OK) else None


def _code_digest() -> str:
    """A digest of every prosky module's source as this process imported it (read at import): any change
    to the code makes new packages."""
    h = hashlib.sha256()
    for path in sorted(ROOT.rglob("*.py")):
        h.update(str(path.relative_to(ROOT)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _machine_digest() -> str:
    """The CPU's model and instruction-set flags (packages hold code compiled for them)."""
    text = platform.machine() + platform.processor()
    try:
        with open("/proc/cpuinfo") as f:
            lines = [ln for ln in f if ln.startswith(("model name", "flags"))]
        text += "".join(sorted(set(lines)))
    except OSError:
        pass
    return hashlib.sha256(text.encode()).hexdigest()


CODE_DIGEST = _code_digest()
MACHINE_DIGEST = _machine_digest()
#: The subfolder of this torch, this prosky source and this CPU (every key holds the three too).
SETUP = hashlib.sha256(f"{torch.__version__} {CODE_DIGEST} {MACHINE_DIGEST}".encode()).hexdigest()[:16]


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
        parts = {"torch": torch.__version__, "code": CODE_DIGEST, "machine": MACHINE_DIGEST,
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
    from .episode_runner import EpisodeRunner, start_episode

    torch.set_num_threads(request.threads)
    env = UavNomaEnv(request.scenario, num_envs=request.num_envs, dtype=request.dtype, users=request.users)
    runner = EpisodeRunner(env, request.envs_per_genome, True, request.chunk, request.unroll, True,
                           request.options)
    step, carry = start_episode(env)
    example = (*carry, *request.params)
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
    """The package's loader (`run(list of tensors) -> list of tensors`), or None if it cannot be loaded;
    then the file is removed, so that a builder makes it again: at the next exit where it is not a zip
    archive (cut short, say), else (a package this process cannot load: its temporary folder unwritable,
    another torch's loader) after `RETRY_FAILED_S`, since a `KEY.failed` file records the error."""
    try:
        loader = torch._C._aoti.AOTIModelPackageLoader(str(path), "model", False, 1, -1)
    except Exception:
        try:
            if zipfile.is_zipfile(path):
                _record_failure(path.parent, path.stem, f"loading {path.name}: {traceback.format_exc()}")
            path.unlink(missing_ok=True)
        except OSError:
            pass
        return None
    _marked.pop(path, None)
    mark_used(path)  # used now: a builder prunes the packages unused for `MAX_UNUSED_S`
    return loader


def _record_failure(folder: Path, key: str, text: str) -> None:
    """Write `KEY.failed` (whole, or not at all: a temporary name, renamed)."""
    tmp = folder / f".{key}.failed.{os.getpid()}"
    try:
        tmp.write_text(text)
        os.replace(tmp, folder / f"{key}.failed")
    except OSError:
        tmp.unlink(missing_ok=True)


def _failed_recently(folder: Path, key: str) -> bool:
    """Whether a build of `key` failed less than `RETRY_FAILED_S` ago."""
    try:
        return time.time() - (folder / f"{key}.failed").stat().st_mtime < RETRY_FAILED_S
    except OSError:
        return False


def _last_use(folder: Path | int) -> float:
    """When a process last used a setup's subfolder (a path, or an open descriptor of it): the newest of
    its own and its entries' mtimes (a process touches the packages it runs: `mark_used`); links are not
    followed."""
    times = [os.stat(folder).st_mtime]
    with os.scandir(folder) as entries:
        for entry in entries:
            try:
                times.append(entry.stat(follow_symlinks=False).st_mtime)
            except OSError:  # removed meanwhile
                pass
    return max(times)


def _only_ours(fd: int) -> bool:
    """Whether the open folder holds nothing but this module's files (or links by their names)."""
    with os.scandir(fd) as entries:
        return all(_OUR_FILE.fullmatch(e.name) and not e.is_dir(follow_symlinks=False) for e in entries)


def _empty(fd: int) -> None:
    """Unlink this module's files from the open folder (a link: the link, not its target), its lock
    last, so that a folder left half-emptied by an error is still recognised as a setup's."""
    names = sorted(os.listdir(fd), key=lambda n: n == LOCK_NAME)
    for name in names:
        if _OUR_FILE.fullmatch(name):
            os.unlink(name, dir_fd=fd)


def _remove_setup(folder: Path, used: float) -> bool:
    """Remove another setup's subfolder, judged unused since `used`, if it holds only this module's
    files and no builder works there; True if removed.

    The folder is opened without following a link, its lock taken and its contents and last use read
    again; it is renamed to a hidden name (`_REMOVING`), read once more (a process that wrote into it
    just before the rename puts it back), then emptied through its descriptor and removed. From the
    rename on no process of its setup finds it (one that comes makes a fresh folder), and a link swapped
    in is never followed. An error after the rename puts the folder back under its name where it can."""
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
    lock = parent = None
    try:
        try:
            lock = os.open(LOCK_NAME, os.O_RDWR | os.O_NOFOLLOW, dir_fd=fd)
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:  # no lock file any more, or a builder works there
            return False
        if not _only_ours(fd) or _last_use(fd) > used:
            return False  # something of someone else's, or used since it was judged
        parent = os.open(folder.parent, os.O_RDONLY | os.O_DIRECTORY)
        hidden = f".{folder.name}.removing.{os.getpid()}"
        os.rename(folder.name, hidden, src_dir_fd=parent, dst_dir_fd=parent)
        try:
            if not _only_ours(fd) or _last_use(fd) > used:
                raise InterruptedError("written to just before it was renamed")
            _empty(fd)
            os.rmdir(hidden, dir_fd=parent)
            return True
        except OSError:
            try:
                os.rename(hidden, folder.name, src_dir_fd=parent, dst_dir_fd=parent)
            except OSError:  # a fresh folder took its name meanwhile: `prune` clears this one later
                pass
            return False
    finally:
        for f in (lock, parent, fd):
            if f is not None:
                os.close(f)


def _clear_leftover(folder: Path) -> bool:
    """Remove a hidden folder that a pruning builder left (`_REMOVING`: it died, or could not put the
    folder back), if it holds only this module's files; True if removed."""
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
    try:
        if not _only_ours(fd):
            return False
        _empty(fd)
    finally:
        os.close(fd)
    folder.rmdir()
    return True


def prune(folder: Path, now: float | None = None) -> list[Path]:
    """Keep the cache from growing without bound (run by a builder, holding `folder`'s lock). In
    `folder`: remove the packages and failure records unused for `MAX_UNUSED_S`, and the temporary
    request and failure files older than `MIN_IDLE_S` (of processes that died writing them; `_main`
    removes a dead builder's package files before). Beside it: remove the other setups'
    subfolders unused for `MAX_UNUSED_S`, and those past the `KEEP_SETUPS` most recently used that no
    process used for `MIN_IDLE_S`, where they hold only this module's files (one holding anything else
    is left as it is; so is one a builder works in), empty setup-named folders idle for `MIN_IDLE_S`,
    and what a pruning builder left half-removed for as long. A subfolder is another setup's by its name
    and its builder lock. The paths removed."""
    now = time.time() if now is None else now
    removed = []
    with os.scandir(folder) as entries:
        for entry in entries:
            if not _OUR_FILE.fullmatch(entry.name) or entry.name in (LOCK_NAME, LOG_NAME):
                continue
            temporary = entry.name.startswith(".")
            if not (temporary or entry.name.endswith((SUFFIX, ".failed"))):
                continue  # requests wait for this builder
            try:
                age = now - entry.stat(follow_symlinks=False).st_mtime
                if age > (MIN_IDLE_S if temporary else MAX_UNUSED_S):
                    os.unlink(entry.path)
                    removed.append(Path(entry.path))
            except OSError:
                pass
    others = []
    for sibling in folder.parent.iterdir():
        try:
            if sibling.is_symlink() or not sibling.is_dir():
                continue
            if _REMOVING.fullmatch(sibling.name):  # a pruning builder's leftover
                if now - sibling.stat().st_mtime > MIN_IDLE_S and _clear_leftover(sibling):
                    removed.append(sibling)
                continue
            if sibling == folder or not _SETUP_NAME.fullmatch(sibling.name):
                continue
            if (sibling / LOCK_NAME).is_file():
                others.append((_last_use(sibling), sibling))
            elif now - sibling.stat().st_mtime > MIN_IDLE_S and not os.listdir(sibling):
                sibling.rmdir()  # made by a process that never asked for a build
                removed.append(sibling)
        except OSError:
            pass
    others.sort(reverse=True)
    for rank, (used, sibling) in enumerate(others):
        idle = now - used
        try:
            if (idle > MAX_UNUSED_S or (rank >= KEEP_SETUPS and idle > MIN_IDLE_S)) \
                    and _remove_setup(sibling, used):
                removed.append(sibling)
        except OSError:  # another builder removed it meanwhile, or it is not ours to open: on to the next
            pass
    return removed


#: When this process last marked each package it runs as used (`mark_used`; time.time()).
_marked: dict[Path, float] = {}
#: How often a process marks a package it keeps running as used.
MARK_EVERY_S = 3600.0


def mark_used(path: Path | None) -> None:
    """Touch a package this process runs, at most every `MARK_EVERY_S`: a run that loads it once and
    trains for days keeps its setup's subfolder from looking idle to another setup's builder."""
    now = time.time()  # wall clock, as the mtimes a pruning builder compares are
    if path is None or now - _marked.get(path, -MARK_EVERY_S) < MARK_EVERY_S:
        return
    _marked[path] = now
    try:
        os.utime(path)
    except OSError:  # removed meanwhile, or another user's file: the load's own mark stands
        pass


#: Builds asked for by this process: (folder, key) -> request, handed to a builder when it exits.
_pending: dict[tuple[Path, str], BuildRequest] = {}
#: The process whose exit hooks are registered (a forked child registers its own).
_hooked_pid: int | None = None
#: The most builds one process asks for (the first ones): a process that makes new layouts or scenarios
#: all the time would otherwise leave a builder minutes of packages that nothing may load again.
MAX_PENDING = 4


def _forget_parents_requests() -> None:
    """In a forked child: the parent's requests are the parent's to hand over."""
    _pending.clear()


os.register_at_fork(after_in_child=_forget_parents_requests)


def request_build(request: BuildRequest, folder: Path, key: str) -> bool:
    """Ask for `key`'s package to be built when this process exits (a multiprocessing child too, when it
    ends normally), unless it exists, its build failed within `RETRY_FAILED_S`, or `MAX_PENDING`
    builds are asked for already; True if asked. At exit nothing of this process runs any more, so the
    builder never slows its episodes (one beside the quick start's run, on this 2-core VM: 30.9 s
    against 26.6 s without it, ad hoc); the episodes of a process started while it builds share the
    CPU with it."""
    global _hooked_pid
    if (folder / f"{key}{SUFFIX}").exists() or _failed_recently(folder, key) or len(_pending) >= MAX_PENDING:
        return False
    if _hooked_pid != os.getpid():
        _hooked_pid = os.getpid()
        atexit.register(start_pending)
        if multiprocessing.parent_process() is not None:  # a multiprocessing child skips atexit
            multiprocessing.util.Finalize(None, start_pending, exitpriority=0)
    _pending[(folder, key)] = request
    return True


def _try_lock(folder: Path):
    """The folder's builder lock, taken without waiting (an open file: closing it releases), or None
    if a builder holds it."""
    fd = os.open(folder / LOCK_NAME, os.O_CREAT | os.O_RDWR, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


def start_pending() -> list[Path]:
    """Write this process's pending requests into their folders (`KEY.request`, renamed into place) and
    start a builder in each folder where none works (one that works there takes them up before it
    ends); the request files written. Run at exit."""
    written: dict[Path, list[Path]] = {}
    for (folder, key), request in list(_pending.items()):
        del _pending[(folder, key)]
        job, tmp = folder / f"{key}.request", folder / f".{key}.request.{os.getpid()}"
        try:
            folder.mkdir(parents=True, exist_ok=True)  # (pruned as idle while this process ran)
            torch.save({"request": request}, tmp)
            os.replace(tmp, job)
        except Exception:  # a full disk, say: no build, torch.compile stays
            tmp.unlink(missing_ok=True)
            continue
        written.setdefault(folder, []).append(job)
    for folder in written:
        try:
            fd = _try_lock(folder)
            if fd is None:
                continue  # a builder works there: it reads the folder's requests again before it ends
            os.close(fd)  # free for the builder (a second one started meanwhile waits for the first)
            log_path = folder / LOG_NAME  # appended to, and started afresh past 1 MB
            mode = "wb" if log_path.exists() and log_path.stat().st_size > 1 << 20 else "ab"
            safe_path = ["-P"] if sys.version_info >= (3, 11) else []  # no cwd on sys.path
            with open(log_path, mode) as log:
                subprocess.Popen([sys.executable, *safe_path, "-c", BUILDER, str(ROOT), str(folder)],
                                 stdin=subprocess.DEVNULL, stdout=log, stderr=log, start_new_session=True,
                                 cwd=str(folder))
        except Exception:  # no builder now: the requests wait for the next exit's
            continue
    return [job for jobs in written.values() for job in jobs]


def _main(folder: str) -> int:
    """The builder process (`BUILDER`): take the folder's lock (or end at once: the builder that holds it
    looks at the folder again after it lets go), `prune` the cache, then build every `KEY.request` in
    the folder, oldest first, until none is left; the number that failed (each leaves `KEY.failed`
    saying why)."""
    folder_path = Path(folder)
    fd = _try_lock(folder_path)  # released by the kernel when this process ends
    if fd is None:  # a builder works here: it looks at the folder again before it ends
        return 0
    for leftover in folder_path.glob(f".*.tmp{SUFFIX}"):  # of a builder that died mid-build
        leftover.unlink(missing_ok=True)
    try:
        prune(folder_path)
    except OSError:  # an unreadable folder beside it, say: the builds matter more
        pass
    failed, tried = 0, set()

    def waiting() -> list[Path]:  # the requests not tried yet, oldest first
        def age(p: Path) -> float:
            try:
                return p.stat().st_mtime
            except OSError:
                return 0.0

        return sorted((p for p in folder_path.glob("*.request") if p.name not in tried), key=age)

    try:
        while True:
            jobs = waiting()
            if not jobs:
                os.close(fd)  # free; then look once more, for a request written while the lock was held
                fd = None
                if not waiting():
                    return failed
                fd = _try_lock(folder_path)
                if fd is None:  # another builder took the lock meanwhile: those requests are its
                    return failed
                continue
            tried.add(jobs[0].name)
            try:
                failed += _build_job(jobs[0])
            except Exception:  # even recording the failure failed (a full disk): on to the next
                failed += 1
    finally:
        if fd is not None:
            os.close(fd)


def _build_job(job_path: Path) -> int:
    """One job of `_main`: 0 if its package was built (or was not to be: built already, failed within
    `RETRY_FAILED_S`, another setup's), else 1, and `KEY.failed` says why."""
    folder, key = job_path.parent, job_path.name.removesuffix(".request")
    try:
        request: BuildRequest = torch.load(job_path, weights_only=False)["request"]  # our own file
        job_path.unlink(missing_ok=True)
        if (folder / f"{key}{SUFFIX}").exists() or _failed_recently(folder, key):
            return 0
        if request.key() != key:  # not this setup's (a hand-moved file): no record, no build
            return 0
        # a builder that dies while it builds (memory, a compiler's crash) leaves this behind, so that
        # the key waits `RETRY_FAILED_S` like any failure instead of a build at every exit
        _record_failure(folder, key, f"the builder (pid {os.getpid()}) ended while it built this package\n")
        build(request, folder / f"{key}{SUFFIX}")
        (folder / f"{key}.failed").unlink(missing_ok=True)
        return 0
    except Exception:
        job_path.unlink(missing_ok=True)
        _record_failure(folder, key, traceback.format_exc())
        return 1
