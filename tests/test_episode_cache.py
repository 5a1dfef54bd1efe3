"""The episode cache (prosky.train.episode_cache): a run without a package compiles with torch.compile and
asks for a builder at exit; the next evaluator runs the package, with the same numbers and, in a fresh
process, without dynamo; keys follow what is baked in; damaged, failing and locked entries are handled."""

import dataclasses
import json
import os
import subprocess
import sys
import time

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


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """The cache on in a folder of its own, one torch thread; yields (folder, package, torch.compile's
    fitness, eager fitness) once a builder started by a first evaluation has written the package."""
    folder = tmp_path_factory.mktemp("episodes")
    threads = torch.get_num_threads()
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(episode_cache.ENV_VAR, str(folder))
        torch.set_num_threads(1)
        try:
            ev, genomes = evaluator()
            compiled, _ = ev.evaluate(genomes)  # no package yet: torch.compile, and a build is asked for
            ev.close()
            assert ev.runner.package_path is None and not list(folder.iterdir())  # nothing before exit
            assert len(episode_cache.start_pending()) == 1  # what this process's exit does
            packages = []
            for _ in range(600):  # the builder: some 15-30 s here
                packages = list(folder.glob(f"*{episode_cache.SUFFIX}"))
                if packages or list(folder.glob("*.failed")) or not list(folder.glob("*.lock")):
                    break
                time.sleep(0.5)
            failed = [p.read_text() for p in folder.glob("*.failed")]
            assert len(packages) == 1, f"no package: {failed or list(folder.iterdir())}"
            eager, _ = PopulationEvaluator(UavNomaEnv(SCN, num_envs=POP), ev.config, POP).evaluate(genomes)
            yield folder, packages[0], compiled, eager
        finally:
            torch.set_num_threads(threads)


def test_the_next_evaluator_runs_the_package_with_the_same_numbers(cache):
    folder, package, compiled, eager = cache
    ev, genomes = evaluator()
    fitness, _ = ev.evaluate(genomes)  # this process's block and the forked worker's
    ev.close()
    assert ev.runner.package_path == package
    torch.testing.assert_close(fitness, compiled, rtol=1e-6, atol=1e-5)
    torch.testing.assert_close(fitness, eager, rtol=1e-4, atol=1e-3)  # float32 sums in another order
    assert sorted(p.name for p in folder.iterdir()) == ["builder.log", package.name]  # no lock or request
    assert not episode_cache._pending  # nothing more to build


def test_a_fresh_process_runs_the_package_without_dynamo(cache):
    folder, package, compiled, _ = cache
    env = dict(os.environ, **{episode_cache.ENV_VAR: str(folder)})
    out = json.loads(subprocess.run([sys.executable, "-c", FRESH], env=env, check=True, capture_output=True,
                                    text=True, timeout=300).stdout.splitlines()[-1])
    assert out["package"] == str(package)
    assert not out["dynamo"]
    torch.testing.assert_close(torch.tensor(out["fitness"]), compiled, rtol=1e-6, atol=1e-5)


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
    started = []
    monkeypatch.setattr(episode_cache, "request_build", lambda request, folder, key: started.append(key))
    ev, genomes = evaluator(processes=1)
    path = package_path(tmp_path, ev, genomes)
    path.write_bytes(b"not a package")
    fitness, _ = ev.evaluate(genomes)
    assert ev.runner.package_path is None and not path.exists()
    assert set(started) == {path.stem}  # a builder is asked to make it again
    reference, _ = evaluator(processes=1, episode_cache=False)[0].evaluate(genomes)
    torch.testing.assert_close(fitness, reference, rtol=0, atol=0)


def test_a_package_that_fails_to_run_is_dropped(tmp_path, monkeypatch, one_thread):
    monkeypatch.setenv(episode_cache.ENV_VAR, str(tmp_path))
    monkeypatch.setattr(episode_cache, "request_build", lambda *a: False)

    class Refuses:
        def run(self, tensors):
            raise RuntimeError("expected other shapes")

    monkeypatch.setattr(episode_cache, "load", lambda path: Refuses())
    ev, genomes = evaluator(processes=1)
    path = package_path(tmp_path, ev, genomes)
    path.write_bytes(b"stand-in")
    fitness, _ = ev.evaluate(genomes)
    assert ev.runner.package_path is None and not path.exists()
    reference, _ = evaluator(processes=1, episode_cache=False)[0].evaluate(genomes)
    torch.testing.assert_close(fitness, reference, rtol=0, atol=0)


def _request():
    ev, genomes = evaluator(processes=1, episode_cache=False)
    net = ev._load(genomes, POP)
    return ev.runner.build_request(net.params(), net.spec)


def test_a_failed_build_is_recorded_and_not_tried_again(tmp_path, monkeypatch):
    request = _request()
    key = request.key()
    job = tmp_path / f"{key}.request"
    torch.save({"request": request}, job)
    (tmp_path / f"{key}.lock").touch()

    def boom(request, path):
        raise RuntimeError("the exporter refused")

    monkeypatch.setattr(episode_cache, "build", boom)
    assert episode_cache._main(str(job)) == 1
    assert "the exporter refused" in (tmp_path / f"{key}.failed").read_text()
    assert not job.exists() and not (tmp_path / f"{key}.lock").exists()
    monkeypatch.setattr(episode_cache, "_pending", {})
    assert episode_cache.request_build(request, tmp_path, key) is False and not episode_cache._pending


def test_builds_are_asked_for_at_exit_and_one_builder_runs_at_a_time(tmp_path, monkeypatch):
    request = _request()
    key = request.key()
    other = dataclasses.replace(request, threads=request.threads + 1)
    spawned, at_exit = [], []
    monkeypatch.setattr(episode_cache, "_pending", {})
    monkeypatch.setattr(episode_cache.atexit, "register", at_exit.append)
    monkeypatch.setattr(episode_cache.subprocess, "Popen", lambda cmd, **k: spawned.append(cmd))
    assert episode_cache.request_build(request, tmp_path, key) is True
    assert episode_cache.request_build(other, tmp_path, other.key()) is True
    assert at_exit == [episode_cache.start_pending] and not spawned  # registered once; nothing runs yet

    lock = tmp_path / "another key.lock"  # another process's builder works here: a later exit asks again
    lock.touch()
    assert episode_cache.start_pending() == [] and not spawned and not episode_cache._pending
    old = time.time() - episode_cache.STALE_LOCK_S - 60
    os.utime(lock, (old, old))  # that builder died

    episode_cache.request_build(request, tmp_path, key)
    episode_cache.request_build(other, tmp_path, other.key())
    jobs = episode_cache.start_pending()
    assert sorted(j.name for j in jobs) == sorted(f"{k}.request" for k in (key, other.key()))
    assert len(spawned) == 1 and spawned[0][-2:] == [str(j) for j in jobs]  # one builder, both jobs
    assert all(j.exists() and j.with_suffix(".lock").exists() for j in jobs)  # the builder's to remove
    assert episode_cache.start_pending() == [] and len(spawned) == 1  # the same exit hook again: no more


def test_the_cache_is_off_with_0_and_where_its_folder_cannot_be(tmp_path, monkeypatch):
    monkeypatch.setenv(episode_cache.ENV_VAR, "0")
    assert episode_cache.cache_dir() is None
    (tmp_path / "a file").write_text("")
    monkeypatch.setenv(episode_cache.ENV_VAR, str(tmp_path / "a file" / "episodes"))
    assert episode_cache.cache_dir() is None
    monkeypatch.setenv(episode_cache.ENV_VAR, str(tmp_path / "episodes"))
    assert episode_cache.cache_dir() == tmp_path / "episodes" and (tmp_path / "episodes").is_dir()
    monkeypatch.delenv(episode_cache.ENV_VAR)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert episode_cache.cache_dir() == tmp_path / "xdg" / "prosky" / "episodes"
