"""The episode cache (prosky.train.episode_cache): a run without a package compiles with torch.compile and
asks for a builder at exit; the next evaluator runs the package, with the same numbers and, in a fresh
process, without dynamo; keys follow what is baked in; damaged, failing and locked entries are handled."""

import dataclasses
import json
import os
import subprocess
import sys
import time
import types
import zipfile

import pytest
import torch

from prosky.neat.batched_population import PopulationParams
from prosky.neat.tables import TablePopulation
from prosky.sim import UavNomaEnv, presets
from prosky.train import episode_cache
from prosky.train.evaluator import PopulationEvaluator
from prosky.train.neat_trainer import neat_config_for

pytestmark = pytest.mark.skipif(not episode_cache.supported(), reason="this torch cannot load AOTInductor "
                                "packages without inductor")

SCN = presets.reference_code(num_steps=20)  # a short episode: the same graph, fewer steps
POP, BLOCK = 6, 3  # two blocks: one in this process, one in a forked worker

#: A fresh process: the evaluator on the cached package; what it ran and whether dynamo was imported.
FRESH = r"""
import json, sys, torch
torch.set_num_threads(1)
from prosky.neat.tables import TablePopulation
from prosky.sim import UavNomaEnv, presets
from prosky.train.evaluator import PopulationEvaluator
from prosky.train.neat_trainer import neat_config_for
scn = presets.reference_code(num_steps=20)
cfg = neat_config_for(scn, pop_size=6)
ev = PopulationEvaluator(UavNomaEnv(scn, num_envs=6), cfg, 6, compile=True, block=3, processes=2)
fitness, _ = ev.evaluate(TablePopulation(cfg, seed=0).ask())
ev.close()
print(json.dumps({"fitness": fitness.tolist(), "package": str(ev.runner.package_path),
                  "dynamo": "torch._dynamo" in sys.modules}))
"""


def evaluator(processes: int = 2, scn=SCN, **kw) -> tuple[PopulationEvaluator, list]:
    cfg = neat_config_for(scn, pop_size=POP)
    ev = PopulationEvaluator(UavNomaEnv(scn, num_envs=POP), cfg, POP, compile=True, block=BLOCK,
                             processes=processes, **kw)
    return ev, TablePopulation(cfg, seed=0).ask()


def package_path(folder, ev: PopulationEvaluator, genomes):
    """Where the package of `ev`'s blocks of `genomes` goes (a block's request: its shapes)."""
    net = ev._load(genomes, POP)
    block = PopulationParams(*(t[:BLOCK] for t in net.params()))
    return folder / f"{ev.runner.build_request(block, net.spec).key()}{episode_cache.SUFFIX}"


def builder_done(folder) -> bool:
    """No request left in `folder` and its builder lock free."""
    if list(folder.glob("*.request")):
        return False
    fd = episode_cache._try_lock(folder)
    if fd is None:
        return False
    os.close(fd)
    return True


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """The cache on in a folder of its own, one torch thread; yields (the cache's folder, the package,
    torch.compile's fitness, eager fitness) once a builder started at a first evaluation's "exit" has
    written the package (in the folder's subfolder for this setup)."""
    base = tmp_path_factory.mktemp("episodes")
    folder = base / episode_cache.SETUP
    threads = torch.get_num_threads()
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(episode_cache.ENV_VAR, str(base))
        torch.set_num_threads(1)
        try:
            ev, genomes = evaluator()
            compiled, _ = ev.evaluate(genomes)  # no package yet: torch.compile, and a build is asked for
            assert ev.runner.package_path is None and ev.runner.last_run == "torch.compile"
            assert [key for _, key in episode_cache._pending] == [package_path(folder, ev, genomes).stem]
            ev.close()  # the worker's exit may start a builder for its own request (the same key)
            assert len(episode_cache.start_pending()) == 1  # what this process's exit does
            for _ in range(600):  # the builder: some 15-30 s here
                if builder_done(folder):
                    break
                time.sleep(0.5)
            packages = list(folder.glob(f"*{episode_cache.SUFFIX}"))
            failed = [p.read_text() for p in folder.glob("*.failed")]
            assert len(packages) == 1 and not failed, f"no package: {failed or list(folder.iterdir())}"
            eager, _ = PopulationEvaluator(UavNomaEnv(SCN, num_envs=POP), ev.config, POP).evaluate(genomes)
            yield base, packages[0], compiled, eager
        finally:
            torch.set_num_threads(threads)


def test_the_next_evaluator_runs_the_package_with_the_same_numbers(cache):
    base, package, compiled, eager = cache
    folder = package.parent
    ev, genomes = evaluator()
    fitness, _ = ev.evaluate(genomes)  # this process's block and the forked worker's
    ev.close()
    assert ev.runner.package_path == package and ev.runner.last_run == "package"
    # the package's kernels are inductor's, as torch.compile's are: the same numbers bit for bit, so a
    # run resumed on the other path ends where the unbroken run would
    torch.testing.assert_close(fitness, compiled, rtol=0, atol=0)
    torch.testing.assert_close(fitness, eager, rtol=1e-4, atol=1e-3)  # float32 sums in another order
    # no request or temporary file left, the lock free
    assert {p.name for p in folder.iterdir()} == {"builder.log", episode_cache.LOCK_NAME, package.name}
    fd = episode_cache._try_lock(folder)
    assert fd is not None
    os.close(fd)
    assert not episode_cache._pending  # nothing more to build


def test_a_fresh_process_runs_the_package_without_dynamo(cache):
    base, package, compiled, _ = cache
    env = dict(os.environ, **{episode_cache.ENV_VAR: str(base)})
    out = json.loads(subprocess.run([sys.executable, "-c", FRESH], env=env, check=True, capture_output=True,
                                    text=True, timeout=300).stdout.splitlines()[-1])
    assert out["package"] == str(package)
    assert not out["dynamo"]
    torch.testing.assert_close(torch.tensor(out["fitness"]), compiled, rtol=0, atol=0)


def test_keys_follow_what_the_package_bakes_in():
    ev, genomes = evaluator(processes=1, episode_cache=False)
    net = ev._load(genomes, POP)
    request = ev.runner.build_request(net.params(), net.spec)
    key = request.key()
    assert key == ev.runner.build_request(net.params(), net.spec).key()  # the same request, the same key
    users = request.users.clone()
    users[:, 0, 0] += 1.0
    variants = {
        "scenario": dataclasses.replace(request, scenario=SCN.replace(rmin=0.5)),
        "users": dataclasses.replace(request, users=users),
        "threads": dataclasses.replace(request, threads=request.threads + 1),
        "spec": dataclasses.replace(request, spec=net.spec._replace(depth=net.spec.depth + 1)),
        "shapes": dataclasses.replace(request, params=tuple(t[:1] for t in request.params)),
        "options": dataclasses.replace(request, options={**request.options, "size_asserts": True}),
        "dtype": dataclasses.replace(request, dtype=torch.float64),
        "unroll": dataclasses.replace(request, unroll=2),
    }
    keys = {name: r.key() for name, r in variants.items()}
    assert key not in keys.values() and len(set(keys.values())) == len(keys), keys


def test_a_damaged_package_is_removed_and_torch_compile_serves(tmp_path, monkeypatch, one_thread):
    monkeypatch.setenv(episode_cache.ENV_VAR, str(tmp_path))
    started, real_request_build = [], episode_cache.request_build
    monkeypatch.setattr(episode_cache, "request_build", lambda request, folder, key: started.append(key))
    ev, genomes = evaluator(processes=1)
    path = package_path(episode_cache.cache_dir(), ev, genomes)  # tmp_path's subfolder for this setup
    path.write_bytes(b"not a package")
    fitness, _ = ev.evaluate(genomes)
    assert ev.runner.package_path is None and not path.exists()
    assert set(started) == {path.stem}  # a builder is asked to make it again
    reference, _ = evaluator(processes=1, episode_cache=False)[0].evaluate(genomes)
    torch.testing.assert_close(fitness, reference, rtol=0, atol=0)
    assert not path.with_suffix(".failed").exists()  # cut short: built again at the next exit
    with zipfile.ZipFile(path, "w") as z:  # a whole archive this loader cannot load
        z.writestr("something", "else")
    started.clear()
    ev, genomes = evaluator(processes=1)
    ev.evaluate(genomes)
    assert ev.runner.last_run == "torch.compile" and not path.exists() and set(started) == {path.stem}
    assert "loading" in path.with_suffix(".failed").read_text()
    monkeypatch.setattr(episode_cache, "_pending", {})
    request = ev.runner.build_request(PopulationParams(*(t[:BLOCK] for t in ev.net.params())), ev.net.spec)
    assert real_request_build(request, path.parent, path.stem) is False  # it waits a day


def test_inputs_the_package_was_not_built_for_go_through_torch_compile(cache, monkeypatch, one_thread):
    base, package, compiled, _ = cache
    monkeypatch.setenv(episode_cache.ENV_VAR, str(base))
    ev, genomes = evaluator(processes=1)
    net = ev._load(genomes, POP)
    block = PopulationParams(*(t[:BLOCK] for t in net.params()))
    fitness, _ = ev.runner.run(block, net.spec)
    assert ev.runner.last_run == "package"
    # the same values, laid out otherwise: the package would read them as contiguous (AOTInductor checks
    # nothing), so they must not reach it
    w = block.input_weight
    strided = block._replace(input_weight=w.transpose(1, 2).contiguous().transpose(1, 2))
    assert not strided.input_weight.is_contiguous() and torch.equal(strided.input_weight, w)
    again, _ = ev.runner.run(strided, net.spec)
    assert ev.runner.last_run == "torch.compile"
    torch.testing.assert_close(again, fitness, rtol=0, atol=0)
    # the same values in another dtype (the activation ids, which this config's forward never reads)
    typed = block._replace(activation=block.activation.to(torch.int32))
    assert torch.equal(typed.activation, block.activation)
    again, _ = ev.runner.run(typed, net.spec)
    assert ev.runner.last_run == "torch.compile"
    torch.testing.assert_close(again, fitness, rtol=0, atol=0)
    ev.runner.run(block, net.spec)
    assert ev.runner.last_run == "package"  # and the package again for its own inputs
    torch.testing.assert_close(fitness, compiled[:BLOCK], rtol=0, atol=0)


def test_a_forked_worker_lets_go_of_its_package(cache, tmp_path, monkeypatch, one_thread):
    base, package, compiled, _ = cache
    monkeypatch.setenv(episode_cache.ENV_VAR, str(base))
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # where the loader unpacks a package
    ev, genomes = evaluator()
    fitness, _ = ev.evaluate(genomes)
    assert len(list(tmp_path.glob("aotinductor_*"))) == 2  # this process's and the worker's
    ev.close()
    assert len(list(tmp_path.glob("aotinductor_*"))) == 1  # the worker's went with it
    ev.runner.release()
    assert not list(tmp_path.glob("aotinductor_*"))
    torch.testing.assert_close(fitness, compiled, rtol=0, atol=0)


def test_a_package_only_for_a_whole_episode_in_one_call():
    from prosky.train.episode_runner import EpisodeRunner

    env = UavNomaEnv(SCN, num_envs=2)
    assert EpisodeRunner(env, 1, True, SCN.num_steps, 1, True, {}, episode_cache=True).episode_cache
    assert not EpisodeRunner(env, 1, True, SCN.num_steps // 2, 1, True, {}, episode_cache=True).episode_cache
    assert not EpisodeRunner(env, 1, True, SCN.num_steps, 1, False, {}, episode_cache=True).episode_cache


def _request():
    ev, genomes = evaluator(processes=1, episode_cache=False)
    net = ev._load(genomes, POP)
    return ev.runner.build_request(net.params(), net.spec)


def test_a_failed_build_is_recorded_and_tried_again_a_day_later(tmp_path, monkeypatch):
    request = _request()
    key = request.key()
    torch.save({"request": request}, tmp_path / f"{key}.request")

    def boom(request, path):
        raise RuntimeError("the exporter refused")

    monkeypatch.setattr(episode_cache, "build", boom)
    assert episode_cache._main(str(tmp_path)) == 1
    assert "the exporter refused" in (tmp_path / f"{key}.failed").read_text()
    assert not (tmp_path / f"{key}.request").exists()
    monkeypatch.setattr(episode_cache, "_pending", {})
    monkeypatch.setattr(episode_cache.atexit, "register", lambda f: None)
    assert episode_cache.request_build(request, tmp_path, key) is False and not episode_cache._pending
    old = time.time() - episode_cache.RETRY_FAILED_S - 60
    os.utime(tmp_path / f"{key}.failed", (old, old))
    assert episode_cache.request_build(request, tmp_path, key) is True


def test_a_builder_builds_every_request_in_its_folder(tmp_path, monkeypatch):
    request = _request()
    other = dataclasses.replace(request, threads=request.threads + 1)
    built = []

    def fake_build(request, path):  # what build leaves: the package under its name
        built.append(path.name)
        path.write_bytes(b"package")

    monkeypatch.setattr(episode_cache, "build", fake_build)
    for r in (request, other):
        torch.save({"request": r}, tmp_path / f"{r.key()}.request")
    (tmp_path / f".{request.key()}.1234.tmp{episode_cache.SUFFIX}").write_bytes(b"a dead builder's")
    (tmp_path / f"{other.key()}{episode_cache.SUFFIX}").write_bytes(b"built meanwhile")
    unused = tmp_path / f"{'e' * 32}{episode_cache.SUFFIX}"  # pruned first
    unused.write_bytes(b"a package no process loaded for long")
    old = time.time() - episode_cache.MAX_UNUSED_S - 60
    os.utime(unused, (old, old))
    assert episode_cache._main(str(tmp_path)) == 0
    assert built == [f"{request.key()}{episode_cache.SUFFIX}"]  # the other one's package exists already
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [episode_cache.LOCK_NAME, *(f"{r.key()}{episode_cache.SUFFIX}" for r in (request, other))])


def test_builds_are_asked_for_at_exit_and_one_builder_works_in_a_folder(tmp_path, monkeypatch):
    request = _request()
    other = dataclasses.replace(request, threads=request.threads + 1)
    spawned, at_exit = [], []
    monkeypatch.setattr(episode_cache, "_pending", {})
    monkeypatch.setattr(episode_cache, "_hooked_pid", None)  # no hooks yet (earlier tests asked)
    monkeypatch.setattr(episode_cache.atexit, "register", at_exit.append)
    monkeypatch.setattr(episode_cache.subprocess, "Popen", lambda cmd, **k: spawned.append((cmd, k["cwd"])))
    assert episode_cache.request_build(request, tmp_path, request.key()) is True
    assert episode_cache.request_build(other, tmp_path, other.key()) is True
    assert at_exit == [episode_cache.start_pending] and not spawned  # registered once; nothing runs yet
    assert not list(tmp_path.iterdir())

    held = episode_cache._try_lock(tmp_path)  # a builder works here: it takes up the new requests
    jobs = episode_cache.start_pending()
    assert sorted(j.name for j in jobs) == sorted(f"{r.key()}.request" for r in (request, other))
    assert all(j.exists() for j in jobs) and not spawned and not episode_cache._pending
    os.close(held)

    episode_cache.request_build(request, tmp_path, request.key())
    assert episode_cache.start_pending() == [tmp_path / f"{request.key()}.request"]
    assert len(spawned) == 1
    cmd, cwd = spawned[0]
    assert cmd[-2:] == [str(episode_cache.ROOT), str(tmp_path)] and cwd == str(tmp_path)
    assert episode_cache.start_pending() == [] and len(spawned) == 1  # the same exit hook again: no more


def test_the_builder_imports_this_prosky(tmp_path):
    """BUILDER loads prosky from the parent's files, whatever prosky the folder it runs in would find."""
    (tmp_path / "prosky").mkdir()
    (tmp_path / "prosky" / "__init__.py").write_text("raise ImportError('the wrong prosky')\n")
    tail = "from prosky.train.episode_cache import _main\nsys.exit(min(_main(sys.argv[2]), 1))\n"
    assert episode_cache.BUILDER.endswith(tail)
    code = episode_cache.BUILDER.removesuffix(tail) + "import prosky.train.episode_cache as m\n" \
        "print(m.__file__)\n"
    out = subprocess.run([sys.executable, "-c", code, str(episode_cache.ROOT), "-"], cwd=tmp_path, check=True,
                         capture_output=True, text=True).stdout.strip()
    assert out == str(episode_cache.ROOT / "train" / "episode_cache.py")


def test_the_cache_is_off_with_0_and_where_its_folder_cannot_be(tmp_path, monkeypatch):
    setup = episode_cache.SETUP  # this torch's, prosky source's and CPU's subfolder
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv(episode_cache.ENV_VAR, "relative")
    assert episode_cache.cache_dir() == tmp_path / "relative" / setup  # absolute: the builder runs elsewhere
    monkeypatch.setenv(episode_cache.ENV_VAR, "0")
    assert episode_cache.cache_dir() is None
    (tmp_path / "a file").write_text("")
    monkeypatch.setenv(episode_cache.ENV_VAR, str(tmp_path / "a file" / "episodes"))
    assert episode_cache.cache_dir() is None
    monkeypatch.setenv(episode_cache.ENV_VAR, str(tmp_path / "episodes"))
    assert episode_cache.cache_dir() == tmp_path / "episodes" / setup
    assert (tmp_path / "episodes" / setup).is_dir()
    monkeypatch.delenv(episode_cache.ENV_VAR)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert episode_cache.cache_dir() == tmp_path / "xdg" / "prosky" / "episodes" / setup


def test_a_forked_child_hands_over_only_its_own_requests(tmp_path, monkeypatch):
    request = _request()
    monkeypatch.setattr(episode_cache, "_pending", {})
    monkeypatch.setattr(episode_cache, "_hooked_pid", None)
    monkeypatch.setattr(episode_cache.atexit, "register", lambda f: None)
    assert episode_cache.request_build(request, tmp_path, request.key())
    pid = os.fork()
    if pid == 0:  # the child (os.register_at_fork cleared its copy): it registers its own exit hook
        ok = not episode_cache._pending and episode_cache._hooked_pid != os.getpid()
        other = dataclasses.replace(request, threads=request.threads + 1)
        ok = ok and episode_cache.request_build(other, tmp_path, other.key())
        ok = ok and episode_cache._hooked_pid == os.getpid() and len(episode_cache._pending) == 1
        os._exit(0 if ok else 1)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
    assert list(episode_cache._pending) == [(tmp_path, request.key())]


def test_a_forked_child_keeps_the_loader_it_inherited(tmp_path):
    from prosky.train import episode_runner

    marker = tmp_path / "destroyed"

    class Loader:
        def __del__(self):  # what the real loader's destructor does to the parent's unpacked folder
            marker.write_text(str(os.getpid()))

    runner = episode_runner.EpisodeRunner(UavNomaEnv(SCN, num_envs=2), 1, True, SCN.num_steps, 1, True, {})
    runner._package = episode_runner._Loaded("memo", os.getpid(), Loader(), None)
    pid = os.fork()
    if pid == 0:
        runner.release()
        os._exit(0)
    os.waitpid(pid, 0)
    assert not marker.exists()  # the child did not destroy the parent's loader
    runner.release()
    assert marker.read_text() == str(os.getpid())  # the parent's own release does


def test_a_builder_that_dies_while_building_leaves_a_failure(tmp_path, monkeypatch):
    request = _request()
    key = request.key()
    torch.save({"request": request}, tmp_path / f"{key}.request")
    seen = []

    def dies(request, path):  # the marker is there while it builds; this build "ends" the builder
        seen.append((tmp_path / f"{key}.failed").read_text())
        raise SystemExit("killed")

    monkeypatch.setattr(episode_cache, "build", dies)
    with pytest.raises(SystemExit):
        episode_cache._main(str(tmp_path))
    assert "ended while it built" in seen[0]
    assert "ended while it built" in (tmp_path / f"{key}.failed").read_text()
    assert not (tmp_path / f"{key}.request").exists() and builder_done(tmp_path)


def test_a_second_builder_ends_at_once_and_another_setups_request_is_skipped(tmp_path, monkeypatch):
    request = _request()
    key = request.key()
    job = tmp_path / f"{key}.request"
    torch.save({"request": request}, job)
    monkeypatch.setattr(episode_cache, "build", lambda r, p: pytest.fail("built"))
    held = episode_cache._try_lock(tmp_path)
    assert episode_cache._main(str(tmp_path)) == 0 and job.exists()  # the holder takes it up
    os.close(held)
    moved = tmp_path / f"{'0' * 32}.request"  # a request under a key this code does not give it
    job.rename(moved)
    assert episode_cache._main(str(tmp_path)) == 0
    assert not moved.exists() and not list(tmp_path.glob("*.failed"))  # dropped, nothing recorded


_FILES = (episode_cache.LOCK_NAME, episode_cache.LOG_NAME, f"{'a' * 32}{episode_cache.SUFFIX}",
          f"{'b' * 32}.request", f".{'c' * 32}.4321.tmp{episode_cache.SUFFIX}", f"{'d' * 32}.failed")


def _setup_folder(root, name: str, age_s: float, now: float, extra: str | None = None):
    """A setup subfolder `name` of `root` as this module leaves one (`_FILES`: lock, log, a package, a
    request, a build's temporary file, a failure), every file and the folder last touched `age_s` before
    `now`; `extra` names a file of someone else's."""
    folder = root / name
    folder.mkdir()
    for f in _FILES + ((extra,) if extra else ()):
        (folder / f).write_bytes(b"x")
        os.utime(folder / f, (now - age_s, now - age_s))
    os.utime(folder, (now - age_s, now - age_s))
    return folder


def _age(path, days: float, now: float) -> None:
    os.utime(path, (now - days * 24 * 3600, now - days * 24 * 3600))


def test_a_builder_prunes_what_no_process_used_for_long(tmp_path):
    """Its own folder loses the packages and failure records unused for MAX_UNUSED_S and dead processes'
    temporary files; beside it, other setups' subfolders past the KEEP_SETUPS most recently used go once
    idle for MIN_IDLE_S, as do empty setup-named folders; a folder used since (by its newest file, not
    its own mtime), one a builder works in, one holding a file not of this module, and one without a
    builder lock stay as they are."""
    now = time.time()
    assert (episode_cache.MAX_UNUSED_S, episode_cache.MIN_IDLE_S) == (30 * 24 * 3600, 24 * 3600)
    assert episode_cache.KEEP_SETUPS == 3
    mine = _setup_folder(tmp_path, "0" * 16, 0, now)
    stale = {f"{'e' * 32}{episode_cache.SUFFIX}": 31, f"{'d' * 32}.failed": 31, f".{'f' * 32}.request.77": 2}
    kept = {f"{'a' * 32}{episode_cache.SUFFIX}": 29, f"{'b' * 32}.request": 40, f".{'9' * 32}.failed.78": 0.5}
    for name, days in {**stale, **kept}.items():
        (mine / name).write_bytes(b"x")
        _age(mine / name, days, now)
    recent = _setup_folder(tmp_path, "1" * 16, 40 * 24 * 3600, now)  # old, but a package of it ran now
    _age(recent / f"{'a' * 32}{episode_cache.SUFFIX}", 0.05, now)
    for name, days in {"2" * 16: 0.1, "3" * 16: 0.2, "4" * 16: 0.5, "5" * 16: 2, "6" * 16: 3}.items():
        _setup_folder(tmp_path, name, days * 24 * 3600, now)
    busy = _setup_folder(tmp_path, "7" * 16, 40 * 24 * 3600, now)  # a builder holds its lock
    shared = _setup_folder(tmp_path, "8" * 16, 40 * 24 * 3600, now, extra="notes.txt")  # someone's file
    no_lock = tmp_path / ("9" * 16)  # no builder lock: not a setup's subfolder
    no_lock.mkdir()
    (no_lock / f"{'a' * 32}{episode_cache.SUFFIX}").write_bytes(b"x")
    _age(no_lock, 90, now)
    empty = tmp_path / ("a" * 16)  # made by a process that never asked for a build
    empty.mkdir()
    _age(empty, 2, now)
    (tmp_path / ("b" * 16)).mkdir()  # the same, made just now: kept
    held = episode_cache._try_lock(busy)
    try:
        removed = episode_cache.prune(mine, now)
    finally:
        os.close(held)
    # by last use: 1 (0.05 days), 2, 3 the three kept; 4 (0.5 days idle) stays too; 5 and 6 go
    assert sorted(p.name for p in removed) == sorted([*stale, "5" * 16, "6" * 16, "a" * 16])
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted(["0" * 16, "1" * 16, "2" * 16, "3" * 16, "4" * 16, "7" * 16, "8" * 16, "9" * 16,
                           "b" * 16])
    assert sorted(p.name for p in mine.iterdir()) == sorted((set(kept) | set(_FILES)) - set(stale))
    assert len(list(busy.iterdir())) == len(_FILES) and len(list(shared.iterdir())) == len(_FILES) + 1
    assert len(list(no_lock.iterdir())) == 1


def test_a_setup_unused_for_a_month_goes_even_among_the_most_recent(tmp_path):
    now = time.time()
    mine = _setup_folder(tmp_path, "0" * 16, 0, now)
    _setup_folder(tmp_path, "1" * 16, 31 * 24 * 3600, now)
    _setup_folder(tmp_path, "2" * 16, 10 * 24 * 3600, now)
    assert episode_cache.prune(mine, now) == [tmp_path / ("1" * 16)]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["0" * 16, "2" * 16]


def test_a_setup_used_after_it_was_judged_idle_stays(tmp_path):
    """`_remove_setup` reads the last use again once it holds the folder's lock."""
    now = time.time()
    folder = _setup_folder(tmp_path, "1" * 16, 40 * 24 * 3600, now)
    judged = episode_cache._last_use(folder)
    os.utime(folder / f"{'a' * 32}{episode_cache.SUFFIX}")  # a process ran a package meanwhile
    assert episode_cache._remove_setup(folder, judged) is False
    assert len(list(folder.iterdir())) == len(_FILES)
    assert episode_cache._remove_setup(folder, episode_cache._last_use(folder)) is True
    assert not list(tmp_path.iterdir())  # nor its hidden name left behind


def test_a_package_in_use_is_marked_every_so_often(tmp_path, monkeypatch):
    package = tmp_path / f"{'a' * 32}{episode_cache.SUFFIX}"
    package.write_bytes(b"x")
    clock = [time.time()]
    monkeypatch.setattr(episode_cache, "time", types.SimpleNamespace(time=lambda: clock[0]))
    monkeypatch.setattr(episode_cache, "_marked", {})
    episode_cache.mark_used(None)  # no package: nothing to mark
    for step, marked in ((0, True), (episode_cache.MARK_EVERY_S - 1, False), (2, True)):
        clock[0] += step
        _age(package, 5, time.time())
        episode_cache.mark_used(package)
        assert (time.time() - package.stat().st_mtime < 60) is marked


def test_a_load_marks_its_package_used(cache):
    _, package, _, _ = cache
    old = time.time() - 10 * 24 * 3600
    os.utime(package, (old, old))
    loader = episode_cache.load(package)
    assert loader is not None and time.time() - package.stat().st_mtime < 60


def test_a_builder_looks_again_after_it_lets_go(tmp_path, monkeypatch):
    """A request written just as the builder lets go of the lock is built by it, unless another builder
    took the lock meanwhile (then that one has it)."""
    request = _request()
    later = dataclasses.replace(request, threads=request.threads + 1)
    built, real_close, held, state = [], os.close, [], {}

    def fake_build(request, path):
        built.append(path.stem)
        path.write_bytes(b"package")

    def close_then_write(fd):  # the builder lets go of its lock; a process writes a request just then
        real_close(fd)
        if built and not state["written"]:
            state["written"] = True
            torch.save({"request": later}, tmp_path / f"{later.key()}.request")
            if state["taken"]:  # and its own builder takes the lock
                held.append(episode_cache._try_lock(tmp_path))

    monkeypatch.setattr(episode_cache, "build", fake_build)
    stand_in = types.SimpleNamespace(**{k: getattr(os, k) for k in dir(os) if not k.startswith("__")})
    stand_in.close = close_then_write  # the module's os only: nothing else's closes change
    monkeypatch.setattr(episode_cache, "os", stand_in)
    for taken in (False, True):
        state.update(written=False, taken=taken)
        built.clear()
        for f in tmp_path.glob(f"*{episode_cache.SUFFIX}"):
            f.unlink()
        torch.save({"request": request}, tmp_path / f"{request.key()}.request")
        assert episode_cache._main(str(tmp_path)) == 0
        if not taken:
            assert built == [request.key(), later.key()] and not list(tmp_path.glob("*.request"))
        else:  # the other builder's to build
            assert built == [request.key()] and (tmp_path / f"{later.key()}.request").exists()
    monkeypatch.undo()
    os.close(held[0])


def test_pruning_keeps_what_is_not_plainly_the_caches(tmp_path, monkeypatch):
    """A link to a setup-looking folder elsewhere, and a folder holding a directory under a package's
    name, stay as they are; an error on one folder does not stop the next; a folder written to just
    before its rename is put back; a half-removed hidden folder goes after a day, unless someone's
    file is in it."""
    now = time.time()
    root, elsewhere = tmp_path / "cache", tmp_path / "elsewhere"
    root.mkdir()
    elsewhere.mkdir()
    mine = _setup_folder(root, "0" * 16, 0, now)
    target = _setup_folder(elsewhere, "1" * 16, 40 * 24 * 3600, now)
    (root / ("1" * 16)).symlink_to(target)
    odd = _setup_folder(root, "2" * 16, 40 * 24 * 3600, now)
    (odd / f"{'f' * 32}{episode_cache.SUFFIX}").mkdir()  # a directory, not a package
    _age(odd / f"{'f' * 32}{episode_cache.SUFFIX}", 40, now)
    _age(odd, 40, now)
    for n in ("3" * 16, "4" * 16):
        _setup_folder(root, n, 40 * 24 * 3600, now)
    leftovers = {}
    for name, days, extra in ((".5555555555555555.removing.1", 2, None),
                              (".6666666666666666.removing.2", 0.5, None),
                              (".7777777777777777.removing.3", 2, "notes.txt")):
        leftovers[name] = _setup_folder(root, name, days * 24 * 3600, now, extra=extra)
    real, calls = episode_cache._remove_setup, []

    def fails_once(folder, used):
        calls.append(folder.name)
        if len(calls) == 1:
            raise PermissionError("not ours to open")
        return real(folder, used)

    emptied, real_empty = [], episode_cache._empty

    def spied_empty(fd):  # which folders pruning began to empty
        emptied.append(os.readlink(f"/proc/self/fd/{fd}"))
        real_empty(fd)

    monkeypatch.setattr(episode_cache, "_remove_setup", fails_once)
    monkeypatch.setattr(episode_cache, "_empty", spied_empty)
    removed = episode_cache.prune(mine, now)
    assert not [f for f in emptied if "2222" in f]  # the folder with a directory in it: never begun
    assert len(calls) == 3 and "1" * 16 not in calls  # the link is never a candidate
    failed = calls[0]
    assert sorted(p.name for p in removed) == sorted(
        {"3" * 16, "4" * 16} - {failed} | {".5555555555555555.removing.1"})
    assert len(list(target.iterdir())) == len(_FILES) and (root / ("1" * 16)).is_symlink()
    assert len(list(odd.iterdir())) == len(_FILES) + 1
    (other,) = {"3" * 16, "4" * 16} - {failed}
    assert (root / failed).exists() and not (root / other).exists()
    kept = (".6666666666666666.removing.2", ".7777777777777777.removing.3")  # a fresh one; someone's file
    assert all(leftovers[n].exists() for n in kept)

    folder = _setup_folder(root, "8" * 16, 40 * 24 * 3600, now)
    judged = episode_cache._last_use(folder)
    answers = iter([True, False])  # ours before the rename; someone's file in it just after
    monkeypatch.setattr(episode_cache, "_only_ours", lambda fd: next(answers))
    assert real(folder, judged) is False
    assert len(list(folder.iterdir())) == len(_FILES)  # back under its name, whole
    assert not [p for p in root.iterdir() if p.name.startswith(".8888")]


def test_a_request_is_written_where_its_folder_was_pruned(tmp_path, monkeypatch):
    request = _request()
    folder = tmp_path / ("0" * 16)
    monkeypatch.setattr(episode_cache, "_pending", {})
    monkeypatch.setattr(episode_cache, "_hooked_pid", None)
    monkeypatch.setattr(episode_cache.atexit, "register", lambda f: None)
    monkeypatch.setattr(episode_cache.subprocess, "Popen", lambda cmd, **k: None)
    assert episode_cache.request_build(request, folder, request.key()) is True  # the folder is gone
    assert episode_cache.start_pending() == [folder / f"{request.key()}.request"]
    assert (folder / f"{request.key()}.request").exists()
