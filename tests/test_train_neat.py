"""ProSky training: batched evaluation, TensorBoard tags, resume equality, multi-seed batching."""

from __future__ import annotations

import json
import math
import os
import pickle
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from _genomes import random_genomes
from torch._dynamo.utils import counters

import prosky.train.evaluator as evaluator_module
from prosky.errors import ArgumentError, MissingFileError
from prosky.neat import compile_genome
from prosky.neat.reporting import Reporter
from prosky.neat.tables.population import RowsStack
from prosky.sim import UavNomaEnv, presets, rollout
from prosky.train.episode_runner import supported_options
from prosky.train.evaluate import champion_policy
from prosky.train.evaluator import PopulationEvaluator
from prosky.train.neat_trainer import ENGINES, NeatTrainer, neat_config_for, with_restarts
from prosky.train.worker import EpisodeWorker, can_fork, usable_cpus

TAGS = ("charts/best_fitness", "charts/mean_fitness", "charts/sum_rate_gbps", "charts/fraction_of_bound",
        "charts/SPS", "neat/species", "neat/mean_nodes", "neat/mean_connections")


def small(pop: int = 10, **scn):
    scenario = presets.reference_code(num_steps=60, **scn)
    return scenario, neat_config_for(scenario, pop_size=pop)


def genome_state(trainer: NeatTrainer) -> list:
    """Every population's genomes as comparable tuples."""
    out = []
    for pop in trainer.populations:
        for g in pop.genomes():
            out.append((g.key, sorted((k, n.bias, n.response, n.activation) for k, n in g.nodes.items()),
                        sorted((k, c.weight, c.enabled) for k, c in g.connections.items())))
    return out


@pytest.mark.parametrize("engine", ENGINES)
def test_fitness_is_mean_episode_reward_of_each_genome(engine):
    scn, cfg = small(pop=6)
    trainer = NeatTrainer(scn, cfg, [3], engine=engine)
    for _ in range(3):  # bred genomes too
        trainer.step()
    fitness, mean_se = trainer.evaluator.evaluate(trainer.populations[0].ask())
    for g, f, se in zip(trainer.populations[0].genomes(), fitness.tolist(), mean_se.tolist(), strict=True):
        env = UavNomaEnv(scn, num_envs=1)
        res = rollout(env, champion_policy(compile_genome(g, cfg)))
        assert res.mean_reward[0].item() == pytest.approx(f, rel=1e-5)
        assert res.mean_se[0].sum().item() == pytest.approx(se, rel=1e-5)


def assert_same_evaluation(a, b, genomes, tol: float = 1e-6, fitness_atol: float | None = None) -> None:
    """Evaluators a and b give the same (fitness, summed SE) for `genomes`."""
    (fa, sa), (fb, sb) = a.evaluate(genomes), b.evaluate(genomes)
    torch.testing.assert_close(fa, fb, rtol=tol, atol=tol if fitness_atol is None else fitness_atol)
    torch.testing.assert_close(sa, sb, rtol=tol, atol=tol)


@pytest.mark.parametrize("obs_state", ["rates", "current"])
def test_fused_compiled_evaluation_matches_eager(obs_state: str):
    scn, cfg = small(pop=8, obs_state=obs_state)
    eager = NeatTrainer(scn, cfg, [1], compile=False)
    fused = NeatTrainer(scn, cfg, [1], compile=True)
    assert_same_evaluation(fused.evaluator, eager.evaluator, eager.populations[0].ask(), 1e-5, 1e-4)


_CACHE_SCRIPT = """
import json, sys
sys.path.insert(0, sys.argv[1])
import torch
from torch._dynamo.utils import counters
from test_train_neat import small
from prosky.sim import UavNomaEnv
from prosky.train.evaluator import PopulationEvaluator
from prosky.neat.tables import TablePopulation

def fitness(rmin, compile):
    scn, cfg = small(pop=6, rmin=rmin)
    genomes = TablePopulation(cfg, seed=5).ask()
    counters.clear()
    f = PopulationEvaluator(UavNomaEnv(scn, num_envs=6), cfg, 6, compile=compile).evaluate(genomes)[0]
    return f.tolist(), counters["inductor"]["fxgraph_cache_hit"], counters["inductor"]["fxgraph_cache_miss"]

out = {"cold": fitness(0.0, True)}
torch._dynamo.reset()  # as a new process would: dynamo traces again, inductor may read its disk cache
out["warm"] = fitness(0.0, True)
out["other_rmin"] = fitness(2.0, True)
out["eager"] = fitness(0.0, False)[0]
out["eager_other_rmin"] = fitness(2.0, False)[0]
print(json.dumps(out))
"""


@pytest.mark.skipif(not supported_options(evaluator_module.LOOP_OPTIONS),
                    reason="this torch's inductor has no option to cache a while_loop")
def test_compiled_episode_loop_enters_the_fx_graph_cache(tmp_path):
    """The while_loop episode is stored in inductor's FX graph cache (LOOP_OPTIONS): a second compile of
    the same episode hits it with the same numbers, and one whose R_min (a constant of the loop body
    only) differs misses it and gets its own numbers."""
    env = dict(os.environ, TORCHINDUCTOR_CACHE_DIR=str(tmp_path / "inductor"))
    tests_dir = os.path.dirname(os.path.abspath(__file__))
    p = subprocess.run([sys.executable, "-c", _CACHE_SCRIPT, tests_dir], capture_output=True, text=True,
                       env=env, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    out = json.loads(p.stdout.strip().splitlines()[-1])
    (cold, cold_hits, cold_misses), (warm, warm_hits, warm_misses) = out["cold"], out["warm"]
    assert (cold_hits, cold_misses) == (0, 1)
    assert (warm_hits, warm_misses) == (1, 0)
    assert warm == cold
    other, other_hits, other_misses = out["other_rmin"]
    assert (other_hits, other_misses) == (0, 1)
    for compiled, eager in ((cold, out["eager"]), (other, out["eager_other_rmin"])):
        torch.testing.assert_close(torch.tensor(compiled), torch.tensor(eager), rtol=1e-5, atol=1e-4)
    assert other != cold


def test_episode_loop_and_chunked_fusion_agree():
    """CPU runs the episode as one torch.while_loop by default; unrolled chunks (other devices' default,
    or episode_loop=False) give the same numbers."""
    scn, cfg = small(pop=6)
    loop = NeatTrainer(scn, cfg, [1], compile=True)
    assert loop.evaluator.episode_loop and loop.evaluator.chunk == scn.num_steps
    chunked = PopulationEvaluator(loop.env, cfg, 6, compile=True, episode_loop=False, chunk=10)
    assert not chunked.episode_loop and chunked.chunk == 10
    assert_same_evaluation(loop.evaluator, chunked, loop.populations[0].ask())


def test_episode_loop_unroll_gives_the_same_numbers():
    """The episode loop's body may hold several steps (UNROLL; a divisor of num_steps is used)."""
    scn, cfg = small(pop=6)
    tr = NeatTrainer(scn, cfg, [1], compile=True)
    genomes = tr.populations[0].ask()
    one = PopulationEvaluator(tr.env, cfg, 6, compile=True, unroll=1)
    seven = PopulationEvaluator(tr.env, cfg, 6, compile=True, unroll=7)  # 60 steps: 6 per iteration
    assert (one.unroll, seven.unroll) == (1, 6)
    assert_same_evaluation(seven, one, genomes)
    with pytest.raises(ValueError, match="unroll: must be an integer >= 1"):
        PopulationEvaluator(tr.env, cfg, 6, compile=True, unroll=0)


def test_compiled_blocks_give_the_numbers_of_one_batch():
    """Blocks of genomes, one episode each (the last block filled up), agree with the whole batch."""
    scn, cfg = small(pop=7)
    tr = NeatTrainer(scn, cfg, [1, 2], compile=False)
    for _ in range(2):  # bred genomes, two populations' rows stacked
        tr.step()
    rows = RowsStack([pop.ask() for pop in tr.populations])
    blocks = PopulationEvaluator(tr.env, cfg, 14, compile=True, block=4)
    assert blocks.block == 4 and blocks.block_env.num_envs == 4
    assert_same_evaluation(blocks, tr.evaluator, rows, 1e-5, 1e-4)
    objects = [g for pop in tr.populations for g in pop.genomes()]
    assert_same_evaluation(blocks, tr.evaluator, objects, 1e-5, 1e-4)
    with pytest.raises(ValueError, match="block: must be an integer >= 1"):
        PopulationEvaluator(tr.env, cfg, 14, compile=True, block=0)


def test_blocks_with_several_envs_a_genome_follow_new_layouts():
    """E = 2 layouts per genome in blocks; after set_users the blocks serve the new layouts."""
    scn, cfg = small(pop=5)
    layouts = torch.tensor(scn.users, dtype=torch.float32).repeat(2, 1, 1)
    layouts[1] = layouts[1].flip(0)
    tr = NeatTrainer(scn, cfg, [3], envs_per_genome=2, layouts=layouts, compile=False)
    tr.step()
    genomes = tr.populations[0].ask()
    blocks = PopulationEvaluator(tr.env, cfg, 5, 2, compile=True, block=2)
    assert (blocks.block, blocks.block_env.num_envs) == (2, 4)
    assert_same_evaluation(blocks, tr.evaluator, genomes, 1e-5, 1e-4)
    before = tr.evaluator.evaluate(genomes)[0]
    moved = (layouts + 5.0).clamp(scn.area_min, scn.area_max)  # other positions, other fitness
    tr.env.set_users(moved.repeat(5, 1, 1))
    assert not torch.allclose(tr.evaluator.evaluate(genomes)[0], before)
    graphs = counters["stats"]["unique_graphs"]
    assert_same_evaluation(blocks, tr.evaluator, genomes, 1e-5, 1e-4)
    assert torch.equal(blocks.block_env.users, tr.env.users[:4])
    assert counters["stats"]["unique_graphs"] == graphs  # new layouts reuse the compiled graph


def test_blocks_need_the_same_layouts_for_every_genome():
    scn, cfg = small(pop=4)
    layouts = torch.tensor(scn.users, dtype=torch.float32).repeat(2, 1, 1)
    layouts[1] = layouts[1].flip(0)
    periodic = UavNomaEnv(scn, num_envs=8, users=layouts.repeat(4, 1, 1))  # 2 envs a genome
    assert PopulationEvaluator(periodic, cfg, 4, 2, compile=True, block=3).block == 2  # 2 equal blocks
    mixed = UavNomaEnv(scn, num_envs=4, users=layouts.repeat(2, 1, 1))  # genomes see different layouts
    assert PopulationEvaluator(mixed, cfg, 4, compile=True, block=3).block == 4
    assert PopulationEvaluator(periodic, cfg, 4, 2, compile=False, block=3).block == 4  # eager: one batch


needs_fork = pytest.mark.skipif(not can_fork(), reason="worker processes need fork (Linux)")


@needs_fork
def test_worker_process_gives_the_numbers_of_one_process(monkeypatch):
    """Blocks split round-robin between this process and a forked worker give the numbers, bit for bit,
    of the same blocks in one process: also after the capacities grow (new spec, compiled anew in both)
    and after new layouts (the worker starts again)."""
    monkeypatch.setattr(evaluator_module, "MIN_HIDDEN", 2)  # small first capacities, so that they grow
    monkeypatch.setattr(evaluator_module, "MIN_DEPTH", 2)
    scn, cfg = small(pop=7)
    two = PopulationEvaluator(UavNomaEnv(scn, num_envs=7), cfg, 7, compile=True, processes=2)
    one = PopulationEvaluator(UavNomaEnv(scn, num_envs=7), cfg, 7, compile=True, processes=1, block=4)
    assert (two.block, one.block) == (4, 4)  # 2 blocks, the second filled up with copies
    small_genomes = random_genomes(cfg, 7, seed=1, max_mutations=2)
    grown = random_genomes(cfg, 7, seed=2, max_mutations=60)
    specs = []
    for genomes in (small_genomes, grown):
        (fa, sa), (fb, sb) = two.evaluate(genomes), one.evaluate(genomes)
        assert torch.equal(fa, fb) and torch.equal(sa, sb)
        specs.append(two.net.capacities)
    assert specs[1]["hidden"] > specs[0]["hidden"]  # the second population outgrew the first spec
    (worker,) = two.workers
    assert worker.pid != os.getpid()
    moved = (torch.tensor(scn.users) + 5.0).clamp(scn.area_min, scn.area_max)
    for ev in (two, one):
        ev.env.set_users(moved)
    (fa, _), (fb, _) = two.evaluate(grown), one.evaluate(grown)
    assert torch.equal(fa, fb) and two.workers[0].pid != worker.pid  # a new worker, for the new layouts
    assert torch.equal(two.block_env.users, one.block_env.users)


@needs_fork
def test_a_failed_worker_is_reported_and_replaced():
    scn, cfg = small(pop=4)
    ev = PopulationEvaluator(UavNomaEnv(scn, num_envs=4), cfg, 4, compile=True, processes=2)
    genomes = random_genomes(cfg, 4, seed=3, max_mutations=4)
    before = ev.evaluate(genomes)[0]
    os.kill(ev.workers[0].pid, signal.SIGKILL)
    with pytest.raises(RuntimeError, match=r"episode worker \(pid \d+\) exited with code -9"):
        ev.evaluate(genomes)
    assert ev.workers == []  # closed: the next evaluation forks a new one
    assert torch.equal(ev.evaluate(genomes)[0], before)
    worker = EpisodeWorker(ev.runner)  # an error inside the worker comes back with its traceback
    worker.submit([((), ev.net.spec)])
    with pytest.raises(RuntimeError, match=r"(?s)failed:.*TypeError"):
        worker.collect()
    worker.close()
    with pytest.raises(RuntimeError, match="nothing was submitted"):
        worker.collect()


def _alive(pid: int) -> bool:
    """Whether process `pid` runs (a zombie, dead but not yet reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@needs_fork
def test_worker_ends_with_a_killed_parent_and_ignores_sigint(tmp_path):
    """A worker whose parent is killed (no close, no atexit) exits instead of waiting forever; a SIGINT
    (a terminal's Ctrl-C reaches the whole process group) leaves it serving."""
    script = tmp_path / "parent.py"
    script.write_text(
        "import os, signal, sys\n"
        "sys.path.insert(0, sys.argv[1])\n"
        "from test_train_neat import small\n"
        "from prosky.sim import UavNomaEnv\n"
        "from prosky.train.evaluator import PopulationEvaluator\n"
        "from prosky.train.worker import EpisodeWorker\n"
        "scn, cfg = small(pop=4)\n"
        "ev = PopulationEvaluator(UavNomaEnv(scn, num_envs=4), cfg, 4, compile=True, processes=2)\n"
        "w = EpisodeWorker(ev.runner)\n"
        "os.kill(w.pid, signal.SIGINT)\n"
        "w.submit([])\n"
        "assert w.collect() == []\n"
        "print(w.pid, flush=True)\n"
        "os.kill(os.getpid(), signal.SIGKILL)\n")
    tests_dir = os.path.dirname(os.path.abspath(__file__))
    p = subprocess.run([sys.executable, str(script), tests_dir], capture_output=True, text=True, timeout=120)
    assert p.returncode == -signal.SIGKILL, p.stderr
    pid = int(p.stdout.split()[0])
    for _ in range(100):
        if not _alive(pid):
            break
        time.sleep(0.1)
    else:
        os.kill(pid, signal.SIGKILL)
        pytest.fail(f"worker {pid} outlived its killed parent")


def _in_daemon(_) -> tuple[bool, int]:
    n = evaluator_module.MIN_GENOMES_FOR_WORKERS  # enough genomes for 2 processes elsewhere
    scn, cfg = small(pop=n)
    return can_fork(), PopulationEvaluator(UavNomaEnv(scn, num_envs=n), cfg, n, compile=True).processes


@needs_fork
def test_no_workers_from_a_daemonic_process():
    """multiprocessing.Pool workers are daemonic and may not fork children: one process there."""
    import multiprocessing

    with multiprocessing.get_context("fork").Pool(1) as pool:
        assert pool.map(_in_daemon, [0]) == [(False, 1)]


def test_trainer_arguments_a_user_may_get_wrong_are_refused_by_name(tmp_path):
    scn, cfg = small(pop=4)
    with pytest.raises(ValueError, match=r"^compile: must be True or False, got 'off'"):
        NeatTrainer(scn, cfg, [0], compile="off")  # a non-empty string reads as true
    trainer = NeatTrainer(scn, cfg, [0])
    for bad in (1.5, -1, True):
        with pytest.raises(ValueError, match=r"^generations: must be an integer >= 0"):
            trainer.run(bad)
    with pytest.raises(ValueError, match=r"^checkpoint_every: must be an integer >= 0"):
        trainer.run(1, checkpoint_every=0.5, checkpoint_path=tmp_path / "ck.pkl")
    assert trainer.generation == 0 and not (tmp_path / "ck.pkl").exists()
    with pytest.raises(TypeError, match=r"^scenario: expected a prosky.sim.Scenario"):
        neat_config_for("reference_code")
    with pytest.raises(ValueError, match=r"^ini: must name an INI file, or be None"):
        neat_config_for(scn, "")  # (read as the published INI without its published-code rule before)


def test_processes_argument_is_checked():
    scn, cfg = small(pop=4)
    env = UavNomaEnv(scn, num_envs=4)
    for bad in (0, 1.5, True):
        with pytest.raises(ValueError, match="processes: must be an integer >= 1"):
            PopulationEvaluator(env, cfg, 4, compile=True, processes=bad)
    with pytest.raises(ValueError, match="processes: more than 1 needs compile=True"):
        PopulationEvaluator(env, cfg, 4, compile=False, processes=2)
    assert PopulationEvaluator(env, cfg, 4, compile=False).processes == 1  # eager: one process
    assert PopulationEvaluator(env, cfg, 4, compile=True).processes == 1  # too few genomes for a worker
    n = evaluator_module.MIN_GENOMES_FOR_WORKERS
    threads = torch.get_num_threads()
    try:  # 2 processes by default with 1 torch thread (where 2 cores and fork are there), else 1
        for t, expected in ((1, 2 if can_fork() and usable_cpus() >= 2 else 1), (2, 1)):
            torch.set_num_threads(t)
            many = PopulationEvaluator(UavNomaEnv(scn, num_envs=n), cfg, n, compile=True)
            assert many.processes == expected
    finally:
        torch.set_num_threads(threads)


def test_seeds_batched_equal_independent_runs():
    scn, cfg = small(pop=8)
    both = NeatTrainer(scn, cfg, [4, 5])
    alone = NeatTrainer(scn, cfg, [5])
    for _ in range(3):
        both.step()
        alone.step()
    assert genome_state(both)[8:] == genome_state(alone)
    assert both.populations[1].best_genome.fitness == pytest.approx(alone.populations[0].best_genome.fitness)


def test_restarts_are_checked_and_a_checkpoint_resumes_only_with_its_own(tmp_path):
    """with_restarts sets neat-python's two keys; a config whose species_elitism keeps a species from
    stagnating is refused (it would never restart), and so is resuming across a change of the option."""
    scn, cfg = small(pop=8)
    restarting = with_restarts(cfg, 5)
    assert restarting.stagnation.max_stagnation == 5 and restarting.neat.reset_on_extinction
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="restart_after: must be an integer >= 1"):
            with_restarts(cfg, bad)
    with pytest.raises(ArgumentError, match="--restart-after: the config's species_elitism = 1"):
        with_restarts(cfg.replace(stagnation={"species_elitism": 1}), 5)
    NeatTrainer(scn, cfg, [0]).run(1, checkpoint_path=tmp_path / "ck.pkl")
    with pytest.raises(ArgumentError, match="--restart-after\\) differs .*on_extinction: False -> True"):
        NeatTrainer(scn, restarting, [0]).load_state(tmp_path / "ck.pkl")


@pytest.mark.parametrize("engine", ENGINES)
def test_resume_equals_uninterrupted(tmp_path, engine):
    scn, cfg = small(pop=8)
    straight = NeatTrainer(scn, cfg, [2], engine=engine)
    straight.run(4)
    first = NeatTrainer(scn, cfg, [2], engine=engine)
    first.run(2, checkpoint_every=1, checkpoint_path=tmp_path / "ck.pkl")
    other = NeatTrainer(scn, cfg, [2], engine=next(e for e in ENGINES if e != engine))
    with pytest.raises(ArgumentError, match=f"--resume: the checkpoint was made with --engine {engine}"):
        other.load_state(tmp_path / "ck.pkl")
    resumed = NeatTrainer(scn, cfg, [2], engine=engine)
    resumed.load_state(tmp_path / "ck.pkl")
    assert resumed.generation == 2
    resumed.run(4)
    assert genome_state(resumed) == genome_state(straight)
    assert [h["charts/best_fitness"] for h in resumed.history] == [
        h["charts/best_fitness"] for h in straight.history]


class Extinctions(Reporter):
    """Counts a population's complete extinctions (each one a restart under reset_on_extinction) and
    keeps the best fitness of any generation."""

    def __init__(self) -> None:
        self.count, self.best = 0, -math.inf

    def complete_extinction(self) -> None:
        self.count += 1

    def post_evaluate(self, config, population, species_set, best_genome) -> None:
        self.best = max(self.best, best_genome.fitness)


@pytest.mark.parametrize("engine", ENGINES)
def test_restarted_populations_resume_as_they_ran(tmp_path, engine):
    """Under --restart-after 1 populations restart within a few generations, keep their champions, and
    a checkpoint written between restarts resumes to the uninterrupted run's genomes."""
    scn, cfg = small(pop=8)
    cfg = with_restarts(cfg, 1)
    straight = NeatTrainer(scn, cfg, [2, 3], engine=engine)
    watch = [Extinctions(), Extinctions()]
    for pop, c in zip(straight.populations, watch, strict=True):
        pop.reporters.add(c)
    straight.run(8)
    assert all(c.count >= 1 for c in watch) and straight.generation == 8 and not straight.extinct
    # each champion is the best genome of every generation, before and after the restarts
    assert [p.best_genome.fitness for p in straight.populations] == [c.best for c in watch]
    first = NeatTrainer(scn, cfg, [2, 3], engine=engine)
    first.run(4, checkpoint_every=1, checkpoint_path=tmp_path / "ck.pkl")
    resumed = NeatTrainer(scn, cfg, [2, 3], engine=engine)
    resumed.load_state(tmp_path / "ck.pkl")
    later = [Extinctions(), Extinctions()]  # the populations must restart after the checkpoint too
    for pop, c in zip(resumed.populations, later, strict=True):
        pop.reporters.add(c)
    resumed.run(8)
    assert sum(c.count for c in later) >= 1
    assert genome_state(resumed) == genome_state(straight)
    assert [p.best_genome.fitness for p in resumed.populations] == [
        p.best_genome.fitness for p in straight.populations]


def test_resume_rejects_other_scenario(tmp_path):
    scn, cfg = small(pop=8)
    t = NeatTrainer(scn, cfg, [0])
    t.run(1, checkpoint_path=tmp_path / "ck.pkl")
    other = NeatTrainer(scn.replace(rmin=1.0), cfg, [0])
    with pytest.raises(ArgumentError, match=r"--resume: .*\(checkpoint -> this run: scenario rmin: 0\.0 -> "
                                         r"1\.0\)"):
        other.load_state(tmp_path / "ck.pkl")
    with pytest.raises(ValueError, match=r"seeds \(--seed / --seeds\): \[0\] -> \[1\]"):
        NeatTrainer(scn, cfg, [1]).load_state(tmp_path / "ck.pkl")
    with pytest.raises(ArgumentError, match=r"scenario obs_state: 'rates' -> 'current'"):
        NeatTrainer(scn.replace(obs_state="current"), cfg, [0]).load_state(tmp_path / "ck.pkl")


def test_checkpoint_records_the_evaluation_mode_and_what_was_written(tmp_path):
    scn, cfg = small(pop=8)
    t = NeatTrainer(scn, cfg, [0])
    assert t.last_checkpoint is None
    t.run(1, checkpoint_path=tmp_path / "ck.pkl")
    assert t.last_checkpoint == tmp_path / "ck.pkl"
    compiled = NeatTrainer(scn, cfg, [0], compile=True)  # compiles nothing until it evaluates
    with pytest.raises(ArgumentError, match="--compile: the checkpoint's generations were evaluated eagerly"):
        compiled.load_state(tmp_path / "ck.pkl")


def test_a_checkpoint_resumes_only_on_its_device_type(tmp_path):
    """A CUDA env's random stream is a Philox generator's, a CPU env's a Mersenne Twister's (and the two
    devices round float32 differently): a checkpoint continues on the device type it ran on."""
    from prosky.train.checkpoint import checkpoint_device, read_checkpoint

    scn, cfg = small(pop=8)
    NeatTrainer(scn, cfg, [0]).run(1, checkpoint_path=tmp_path / "ck.pkl")
    state = read_checkpoint(tmp_path / "ck.pkl")
    assert state["device"] == "cpu" and checkpoint_device(state) == "cpu"
    NeatTrainer(scn, cfg, [0]).load_state(dict(state))
    # a dict is checked as a file is: a missing field is named, not a bare KeyError
    with pytest.raises(ArgumentError, match="the state given is not a prosky training checkpoint"):
        NeatTrainer(scn, cfg, [0]).load_state({})
    with pytest.raises(ArgumentError, match="the state given is a damaged checkpoint \\(no env_rng\\)"):
        NeatTrainer(scn, cfg, [0]).load_state({k: v for k, v in state.items() if k != "env_rng"})
    with pytest.raises(ArgumentError, match="--device: the checkpoint's generations ran on cuda, this run's "
                                            "device is cpu; .* \\(resume it with --device cuda\\)"):
        NeatTrainer(scn, cfg, [0]).load_state({**state, "device": "cuda"})
    # checkpoints from before the device was recorded: told by the generator state's size
    old = {k: v for k, v in state.items() if k != "device"}
    assert checkpoint_device(old) == "cpu"
    NeatTrainer(scn, cfg, [0]).load_state(old)
    philox = torch.zeros(16, dtype=torch.uint8)  # a CUDA generator's state
    assert checkpoint_device({**old, "env_rng": philox}) == "cuda"
    if torch.cuda.is_available():
        assert len(torch.Generator(device="cuda").get_state()) == len(philox)


def test_trainer_arguments_are_checked_by_name():
    scn, cfg = small(pop=4)
    for kwargs, message in (({"seeds": [0, 0]}, "seeds: must differ"),
                            ({"seeds": []}, "seeds: must be one or"),
                            ({"seeds": ["a"]}, "seeds: must be one or"),
                            ({"seeds": 0}, "seeds: must be one or"),
                            ({"seeds": [0], "bound_gbps": float("nan")}, "bound_gbps: must be None or"),
                            ({"seeds": [0], "bound_gbps": -1.0}, "bound_gbps: must be None or"),
                            ({"seeds": [0], "envs_per_genome": 2, "layouts": torch.zeros(2, 3, 2)},
                             r"layouts: must have shape \[2, 4, 2\]"),
                            ({"seeds": [0], "layouts": torch.tensor(1.0)}, r"layouts: must have shape"),
                            ({"seeds": [0], "envs_per_genome": 0}, "envs_per_genome: must be an integer"),
                            ({"seeds": [0], "layouts": [[0.0, 0.0]]}, "layouts: must be a tensor")):
        with pytest.raises(ValueError, match=message):
            NeatTrainer(scn, cfg, **kwargs)
    with pytest.raises(TypeError, match="scenario: expected a prosky.sim.Scenario"):
        NeatTrainer(scn.to_dict(), cfg, [0])
    with pytest.raises(TypeError, match="config: expected a prosky.neat.Config"):
        NeatTrainer(scn, "prosky-published.ini", [0])
    six = presets.random_layout(num_users=6, num_steps=5)
    with pytest.raises(ValueError, match="config: its genomes have 11 inputs and 32 outputs, the scenario"):
        NeatTrainer(six, cfg, [0])
    with pytest.raises(ValueError, match="chunk: must be an integer >= 1"):
        PopulationEvaluator(UavNomaEnv(scn, num_envs=4), cfg, 4, chunk=0, episode_loop=False)
    random_los = scn.replace(los_model="al_hourani")
    with pytest.warns(UserWarning, match="compile=True: the fused episode needs los_model 'always'"):
        ev = PopulationEvaluator(UavNomaEnv(random_los, num_envs=4), cfg, 4, compile=True)
    assert ev.compile is False


class Unrebuildable:
    """Pickles, and fails to load as a class changed since the file was written would."""

    def __getstate__(self):
        return {"x": 1}

    def __setstate__(self, state):
        raise TypeError("a class of another prosky")


def test_damaged_checkpoints_are_named(tmp_path):
    from prosky.train.checkpoint import read_checkpoint

    scn, cfg = small(pop=8)
    bad = tmp_path / "bad.pkl"
    for state, flaw in (({"populations": 1}, "is a damaged checkpoint (no scenario, seeds,"),
                        ({"populations": [], **{k: 0 for k in ("scenario", "seeds", "envs_per_genome",
                                                               "env_steps", "history", "env_rng")}},
                         "is a damaged checkpoint (no populations)"),
                        ([1, 2], "is not a prosky training checkpoint"),
                        (b"junk", "is not a readable checkpoint (UnpicklingError: "),
                        (b"\x80\x04\x8e" + b"\xff" * 8 + b".",  # a bytes object past any size
                         "is not a readable checkpoint (OverflowError: "),
                        (pickle.dumps({"populations": [Unrebuildable()]}),
                         "is not a readable checkpoint (TypeError: a class of another prosky")):
        bad.write_bytes(state if isinstance(state, bytes) else pickle.dumps(state))
        with pytest.raises(ArgumentError) as e:
            read_checkpoint(bad)
        assert str(e.value).startswith(f"--resume: {bad} {flaw}"), str(e.value)
        with pytest.raises(ArgumentError, match=re.escape(flaw)):
            NeatTrainer(scn, cfg, [0]).load_state(bad)
    with pytest.raises(MissingFileError, match="--resume: no checkpoint"):
        read_checkpoint(tmp_path / "none.pkl")
    # fields of the wrong type or size, as a hand-edited pickle may hold
    good = tmp_path / "good.pkl"
    NeatTrainer(scn, cfg, [0]).run(1, checkpoint_path=good)
    state = read_checkpoint(good)
    for change, flaw in (({"env_rng": torch.zeros(5, dtype=torch.uint8)}, "env_rng: tensor("),
                         ({"history": None}, "history: None"), ({"env_steps": "x"}, "env_steps: 'x'"),
                         ({"compile": "yes"}, "compile: 'yes'"), ({"device": "tpu"}, "device: 'tpu'"),
                         ({"envs_per_genome": "1"}, "envs_per_genome: '1'"),
                         ({"populations": state["populations"] * 2}, "populations: [")):
        bad.write_bytes(pickle.dumps({**state, **change}))
        damaged = re.escape(f"--resume: {bad} is a damaged checkpoint ({flaw}")
        with pytest.raises(ArgumentError, match=damaged):
            read_checkpoint(bad)
    # a stopped population's record (`extinct` reasons, `frozen` last generations), two seeds of 8
    NeatTrainer(scn, cfg, [0, 1]).run(1, checkpoint_path=good)
    state = read_checkpoint(good)
    last = (list(range(8)), ([1] * 8, [1] * 8), 1)  # (genomes, sizes, species): only their shapes read
    ok = {"extinct": {0: "all species stagnated in generation 0"}, "frozen": {0: last}}
    bad.write_bytes(pickle.dumps({**state, **ok}))
    assert read_checkpoint(bad)["extinct"] == ok["extinct"]
    for change in ({"extinct": ok["extinct"]},  # no last generation kept
                   {"extinct": {0: "x", 1: "y"}, "frozen": {0: last, 1: last}},  # every one stopped
                   {"extinct": {True: "x"}, "frozen": {True: last}},
                   {"extinct": {2: "x"}, "frozen": {2: last}},
                   {"extinct": {0: 5}, "frozen": {0: last}}, {"extinct": {0: "x"}, "frozen": {0: last[:2]}},
                   {"extinct": {0: "x"}, "frozen": {0: (list(range(3)), *last[1:])}},
                   {"extinct": {0: "x"}, "frozen": {0: (5, *last[1:])}},
                   {"extinct": {0: "x"}, "frozen": {0: (last[0], [1] * 8, 1)}},
                   {"extinct": {0: "x"}, "frozen": {0: (last[0], last[1], "1")}}, {"extinct": [0]}):
        bad.write_bytes(pickle.dumps({**state, **change}))
        with pytest.raises(ArgumentError, match=re.escape(f"{bad} is a damaged checkpoint (extinct: ")):
            read_checkpoint(bad)


def test_a_checkpoint_that_cannot_be_read_is_the_argument_s_fault_and_a_failing_disk_is_not(
        tmp_path, monkeypatch):
    import errno

    from prosky.train.checkpoint import read_checkpoint

    path = tmp_path / "ck.pkl"
    path.write_bytes(b"x")
    for number, raised in ((errno.EACCES, ArgumentError), (errno.EIO, OSError)):
        def refuse(self, number=number):
            raise OSError(number, os.strerror(number))

        monkeypatch.setattr(Path, "read_bytes", refuse)
        with pytest.raises(raised, match=os.strerror(number)) as e:
            read_checkpoint(path)
        assert (type(e.value) is ArgumentError) == (number == errno.EACCES)
        assert str(e.value).startswith(f"--resume: cannot read {path}") == (number == errno.EACCES)


def test_resume_of_another_scenario_names_the_scenario_not_the_config(tmp_path):
    """A scenario with more users also sizes the NEAT config's inputs and outputs: the scenario is what
    the user changed, so it is what the refusal names."""
    scn, cfg = small(pop=8)
    NeatTrainer(scn, cfg, [0]).run(1, checkpoint_path=tmp_path / "ck.pkl")
    paper = presets.paper()
    other = NeatTrainer(paper, neat_config_for(paper, pop_size=8), [0])
    with pytest.raises(ArgumentError, match=r"--resume: the checkpoint's run differs from this one "
                                            r"\(checkpoint -> this run: scenario "):
        other.load_state(tmp_path / "ck.pkl")


def test_resume_names_the_config_keys_that_differ(tmp_path):
    scn, cfg = small(pop=8)
    NeatTrainer(scn, cfg, [0]).run(1, checkpoint_path=tmp_path / "ck.pkl")
    other = NeatTrainer(scn, cfg.replace(genome={"enabled_crossover_disable_prob": 0.75}), [0])
    with pytest.raises(ArgumentError, match=r"--resume: .*\[DefaultGenome\] enabled_crossover_disable_prob: "
                                         r"0\.0 -> 0\.75\)$"):
        other.load_state(tmp_path / "ck.pkl")



def test_resume_names_every_difference_at_once(tmp_path):
    """Seeds, NEAT config and evaluation mode all differ: one refusal names all three, so that a user
    does not fix one and learn of the next on the next try."""
    scn, cfg = small(pop=8)
    NeatTrainer(scn, cfg, [0]).run(1, checkpoint_path=tmp_path / "ck.pkl")
    other = NeatTrainer(scn, cfg.replace(neat={"pop_size": 10}), [1], compile=True)
    with pytest.raises(ArgumentError) as e:
        other.load_state(tmp_path / "ck.pkl")
    text = str(e.value)
    assert text.startswith("--resume: the checkpoint's run differs from this one (checkpoint -> this run: "
                           "seeds (--seed / --seeds): [0] -> [1])"), text
    assert "; also --resume: the checkpoint's NEAT config" in text and "[NEAT] pop_size: 8 -> 10" in text
    assert text.endswith("; also --compile: the checkpoint's generations were evaluated eagerly, this run "
                         "would not; the two round float32 differently, so it would not continue that run "
                         "exactly (--compile off, or auto, follows the checkpoint)"), text

def test_default_config_breeds_as_the_published_code_and_an_ini_is_read_as_written(tmp_path):
    from prosky.train.neat_trainer import PUBLISHED_INI

    scn = presets.reference_code()
    assert neat_config_for(scn).genome.enabled_crossover_disable_prob == 0.0  # neat-python 0.92's rule
    assert neat_config_for(scn, PUBLISHED_INI).genome.enabled_crossover_disable_prob == 0.75  # 2.0's
    written = tmp_path / "own.ini"
    written.write_text(PUBLISHED_INI.read_text().replace(
        "[DefaultGenome]\n", "[DefaultGenome]\nenabled_crossover_disable_prob = 0.5\n"))
    assert neat_config_for(scn, written, pop_size=9).genome.enabled_crossover_disable_prob == 0.5


def test_cli_run_writes_tensorboard_tags_and_portable_champion(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from prosky.cli import main

    logdir = tmp_path / "run"
    argv = ["train", "neat", "--generations", "2", "--pop-size", "8", "--logdir", str(logdir),
            "--compile", "off", "--no-progress", "--json"]
    assert main(argv) == 0
    acc = EventAccumulator(str(logdir))
    acc.Reload()
    scalars = set(acc.Tags()["scalars"])
    for tag in TAGS:
        assert tag in scalars, tag
        assert len(acc.Scalars(tag)) == 2
    assert "hyperparameters/text_summary" in acc.Tags()["tensors"]
    text = acc.Tensors("hyperparameters/text_summary")[0].tensor_proto.string_val[0].decode()
    assert "|enabled_crossover_disable_prob|0.0|" in text, text
    assert "|observation|reference_code|" in text and "|obs_state|rates|" in text, text
    # the champion loads with torch alone (prosky not importable) and gives the same actions
    champion = logdir / "champion.pt"
    obs = torch.randn(16, 11) * 20
    torch.save(obs, tmp_path / "obs.pt")
    code = (
        "import sys; sys.modules['prosky'] = None\n"
        "import torch, json\n"
        "extra = {'prosky.json': ''}\n"
        f"m = torch.jit.load({str(champion)!r}, _extra_files=extra)\n"
        f"obs = torch.load({str(tmp_path / 'obs.pt')!r})\n"
        "meta = json.loads(extra['prosky.json'])\n"
        "print(json.dumps({'a': m(obs).argmax(-1).tolist(), 'n': meta['actions']['n_actions']}))\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                       env={"PATH": "/usr/bin:/bin"} | {k: v for k, v in __import__("os").environ.items()
                                                         if k != "PYTHONPATH"})
    assert p.returncode == 0, p.stderr
    import json

    got = json.loads(p.stdout.strip().splitlines()[-1])
    from prosky.train.champion import load_champion

    module, meta = load_champion(champion)
    assert got["n"] == 32 == meta["actions"]["n_actions"]
    assert got["a"] == module(obs).argmax(-1).tolist()


def test_random_layouts_one_per_env_of_each_genome(tmp_path):
    scn, cfg = small(pop=4)
    layouts = presets.sample_layouts(scn, 3, torch.Generator().manual_seed(0))  # [3, 4, 2]
    assert layouts.shape == (3, 4, 2) and bool((layouts == layouts.round()).all())
    trainer = NeatTrainer(scn, cfg, [0], envs_per_genome=3, layouts=layouts)
    assert torch.equal(trainer.env.users[5], layouts[2])  # genome 1, env 2
    fitness, _ = trainer.evaluator.evaluate(trainer.populations[0].ask())
    net = compile_genome(trainer.populations[0].genomes()[1], cfg)
    per_layout = []
    for e in range(3):
        env = UavNomaEnv(scn, num_envs=1, users=layouts[e])
        per_layout.append(rollout(env, champion_policy(net)).mean_reward[0].item())
    assert fitness[1].item() == pytest.approx(sum(per_layout) / 3, rel=1e-5)
    trainer.run(1, checkpoint_path=tmp_path / "ck.pkl")
    other = NeatTrainer(scn, cfg, [0], envs_per_genome=3, layouts=layouts.flip(0))
    with pytest.raises(ArgumentError, match="--resume"):
        other.load_state(tmp_path / "ck.pkl")
    with pytest.raises(ValueError, match="layouts"):
        NeatTrainer(scn, cfg, [0], envs_per_genome=2, layouts=layouts)


def test_many_compiled_trainers_in_one_process(monkeypatch):
    """An R_min sweep builds one trainer per scenario in one process; each compiles the fused rollout."""
    import torch._dynamo

    monkeypatch.setattr(torch._dynamo.config, "recompile_limit", 1)
    for r in (0.0, 1.0):
        scn, cfg = small(pop=4, rmin=r)
        trainer = NeatTrainer(scn, cfg, [0], compile=True)
        fitness, _ = trainer.evaluator.evaluate(trainer.populations[0].ask())
        assert torch.isfinite(fitness).all()


def test_cli_observation_option_trains_on_scaled_inputs(tmp_path, capsys):
    """--observation paper swaps the published raw inputs for the scaled ones; the champion records it."""
    import json

    from prosky.cli import main
    from prosky.train.champion import load_champion

    logdir = tmp_path / "run"
    argv = ["train", "neat", "--generations", "1", "--pop-size", "4", "--observation", "paper",
            "--logdir", str(logdir), "--compile", "off", "--no-progress", "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["env_steps"] == 4 * 300
    module, meta = load_champion(logdir / "champion.pt")
    assert meta["scenario"]["observation"] == "paper"
    assert meta["observation"]["layout"] == "paper" and meta["observation"]["dim"] == 17
    assert module(torch.zeros(1, 17)).shape == (1, 32)
    assert main(["evaluate", "model", str(logdir / "champion.pt"), "--json"]) == 0
    evaluated = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    # on a preset named with --scenario (whose own layout is the raw one), it keeps its scaled inputs
    assert main(["evaluate", "model", str(logdir / "champion.pt"), "--scenario", "reference_code",
                 "--json"]) == 0
    on_preset = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert on_preset["observation"] == evaluated["observation"] == "paper"
    assert on_preset["sum_rate_gbps"] == evaluated["sum_rate_gbps"]
    with pytest.raises(SystemExit) as e:
        main(["train", "neat", "--observation", "pixels", "--logdir", str(tmp_path / "bad")])
    assert e.value.code == 2 and "--observation" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_cli_obs_state_option(tmp_path, capsys):
    """--obs-state current trains on the state after each move; the champion file records it, and
    `evaluate model` runs the champion on the stored scenario (the same episode as the summary's)."""
    import json

    from prosky.cli import main
    from prosky.train.champion import load_champion

    logdir = tmp_path / "run"
    argv = ["train", "neat", "--generations", "2", "--pop-size", "6", "--obs-state", "current",
            "--logdir", str(logdir), "--compile", "off", "--no-progress", "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    _, meta = load_champion(logdir / "champion.pt")
    assert meta["scenario"]["obs_state"] == "current" and meta["observation"]["state"] == "current"
    assert main(["evaluate", "model", str(logdir / "champion.pt"), "--json"]) == 0
    evaluated = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert evaluated["sum_rate_gbps"] == pytest.approx(summary["sum_rate_gbps"], rel=1e-6)
    # on a preset named with --scenario, the champion still gets the inputs it was trained on
    trace = tmp_path / "trace.json"
    assert main(["evaluate", "model", str(logdir / "champion.pt"), "--scenario", "reference_code",
                 "--trace", str(trace), "--json"]) == 0
    on_preset = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert json.loads(trace.read_text())["scenario"]["obs_state"] == "current"
    assert on_preset["obs_state"] == evaluated["obs_state"] == "current"
    assert on_preset["sum_rate_gbps"] == evaluated["sum_rate_gbps"]
    # on paper's physics (post_move: the state after each move is what it shows) with its raw inputs
    assert main(["evaluate", "model", str(logdir / "champion.pt"), "--scenario", "paper", "--trace",
                 str(trace), "--json"]) == 0
    on_paper = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert on_paper["scenario"] == "paper" and on_paper["observation"] == "reference_code"
    assert json.loads(trace.read_text())["scenario"]["timing"] == "post_move"
    # a scenario of another size (6 users: 16 inputs, 64 actions) is refused, naming --scenario
    with pytest.raises(SystemExit) as e:
        main(["evaluate", "model", str(logdir / "champion.pt"), "--scenario", "random_layout",
              "--num-users", "6"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "argument --scenario: " in err and "obs_dim 16 / 64" in err, err
    with pytest.raises(SystemExit) as e:
        main(["train", "neat", "--obs-state", "later", "--logdir", str(tmp_path / "bad")])
    assert e.value.code == 2 and "--obs-state" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_cli_engine_option(tmp_path, capsys):
    """--engine objects trains with the reference engine (recorded in the hyperparameters); a bad name
    exits 2 naming --engine and leaves no run folder."""
    import json

    from prosky.cli import main

    logdir = tmp_path / "objects"
    argv = ["train", "neat", "--generations", "2", "--pop-size", "6", "--compile", "off", "--no-progress",
            "--json", "--engine", "objects", "--logdir", str(logdir)]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["generations"] == 2 and (logdir / "champion.pt").is_file()
    bad = tmp_path / "bad"
    with pytest.raises(SystemExit) as e:
        main(argv[:-3] + ["bogus", "--logdir", str(bad)])
    assert e.value.code == 2 and "--engine" in capsys.readouterr().err
    assert not bad.exists()


def test_topology_picture_draws_every_edge_left_to_right(tmp_path):
    """The picture has no arrowheads, so every enabled edge must run from a column left of its target's."""
    from _genomes import make_config

    from prosky.train.champion import draw_topology, topology_layout

    cfg = make_config(n_in=4, n_out=3)
    genomes = random_genomes(cfg, 30, seed=5, max_mutations=20)
    hidden = 0
    for g in genomes:
        graph, pos = topology_layout(g, cfg)
        assert set(pos) == set(graph.nodes)
        assert all(pos[a][0] < pos[b][0] for a, b in graph.edges), g
        hidden += sum(1 for n in graph.nodes if 0 < pos[n][0] < max(x for x, _ in pos.values()))
    assert hidden, "no genome had a hidden column: the check above tested nothing but inputs -> outputs"
    path = draw_topology(genomes[0], cfg, tmp_path / "g.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("engine", ENGINES)
def test_a_population_going_extinct_leaves_the_others_running_as_alone(tmp_path, engine):
    """`--seeds K` runs K independent populations: one whose every species stagnated (reset_on_extinction
    False) stops there with its champion, while the others go on exactly as they would alone (a
    checkpoint with it stopped resumes to the same run); the run ends when the last one stops."""
    from prosky.neat import CompleteExtinctionException

    scn = presets.reference_code(num_steps=60)
    cfg = neat_config_for(scn, pop_size=10).with_overrides({"DefaultStagnation": {"max_stagnation": 3}})
    early = NeatTrainer(scn, cfg, [3], engine=engine)  # seed 3 goes extinct within a few generations
    with pytest.raises(CompleteExtinctionException, match=r"^seed 3: all species stagnated"):
        early.run(40)
    stop = early.generation
    late = NeatTrainer(scn, cfg, [1], engine=engine)  # seed 1 some generations later
    late.run(stop + 3)
    both = NeatTrainer(scn, cfg, [3, 1], engine=engine)
    ck = tmp_path / "ck.pkl"
    both.run(stop + 3, checkpoint_every=1, checkpoint_path=ck)  # no exception: seed 1 is still alive
    assert both.extinct and both.generations_reached() == [stop, stop + 3] and both.generation == stop + 3
    assert len(both.history) == stop + 3 and both.env_steps == (stop + 3) * 2 * 10 * 60
    assert genome_state(both)[-10:] == genome_state(late)
    assert both.populations[0].generation == early.populations[0].generation  # not told again
    species = early.history[-1]["neat/species"]  # of the generation it stopped in, kept in the means
    assert both._frozen[0][2] == species >= 1 and both.history[-1]["neat/species"] >= (species + 1) / 2
    assert both.champions()[0].fitness == pytest.approx(early.champions()[0].fitness)
    assert both.champions()[1].fitness == pytest.approx(late.champions()[0].fitness)
    resumed = NeatTrainer(scn, cfg, [3, 1], engine=engine)
    resumed.load_state(ck)  # written with seed 3 stopped
    assert resumed.generations_reached() == [stop, stop + 3]
    resumed.run(stop + 6)
    both.run(stop + 6)
    late.run(stop + 6)
    assert genome_state(resumed) == genome_state(both) and genome_state(both)[-10:] == genome_state(late)
    assert resumed.generations_reached() == both.generations_reached() == [stop, stop + 6]
    with pytest.raises(CompleteExtinctionException, match=r"^seed 3: .*; seed 1: all species stagnated"):
        both.run(200)
    assert both.generations_reached()[1] == both.generation > stop + 6
    with pytest.raises(RuntimeError, match=r"every population went extinct"):
        both.step()
    with pytest.raises(RuntimeError, match=r"every population went extinct; a checkpoint"):
        both.save(tmp_path / "other.pkl")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ck.pkl"]


@pytest.mark.parametrize("engine, early", [("tables", 3), ("objects", 4)])  # each at 545 in generation 0
def test_a_population_reaching_the_fitness_threshold_stops_alone(engine, early):
    """As neat-python's run of that seed would, a population whose best fitness reaches the threshold
    stops there (unless no_fitness_termination); the others go on as alone, and the run ends when the
    last one stops, without an exception."""
    scn = presets.reference_code(num_steps=60)
    cfg = neat_config_for(scn, pop_size=10).with_overrides(
        {"NEAT": {"no_fitness_termination": False, "fitness_threshold": 545.0}})
    alone = NeatTrainer(scn, cfg, [1], engine=engine)
    alone.run(3)
    both = NeatTrainer(scn, cfg, [early, 1], engine=engine)
    both.run(3)
    assert both.solved == [early] and both.running and both.generations_reached() == [1, 3]
    assert genome_state(both)[-10:] == genome_state(alone)
    assert both.champions()[0].fitness >= 545.0 > both.champions()[1].fitness
    both.run(50)  # seed 1 reaches it too, later
    assert both.solved == [early, 1] and not both.running and not both.extinct
    assert both.generation == both.generations_reached()[1] < 50
    assert both.champions()[1].fitness >= 545.0
    with pytest.raises(RuntimeError, match=rf"every population stopped \(seed\(s\) \[{early}, 1\] reached"):
        both.step()


def test_a_resume_into_its_own_folder_replaces_the_steps_logged_after_the_checkpoint(tmp_path):
    """A run that logged past its last checkpoint (it crashed, say), resumed into the same folder: the
    generations after the checkpoint are written again, and TensorBoard reads each step once, the
    resumed run's."""
    import shutil

    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from prosky.cli import main

    def train(logdir, *more):
        return main(["train", "neat", "--pop-size", "6", "--logdir", str(logdir), "--compile", "off",
                     "--no-progress", "--json", *more])

    logdir = tmp_path / "run"
    checkpoint = logdir / "checkpoint.pkl"
    assert train(logdir, "--generations", "2") == 0
    at_two = tmp_path / "at_two.pkl"
    shutil.copy(checkpoint, at_two)
    assert train(logdir, "--generations", "3", "--resume", str(checkpoint)) == 0  # logs step 3, then
    shutil.copy(at_two, checkpoint)  # ... "crashes" before its checkpoint: the folder's is generation 2's
    assert train(logdir, "--generations", "4", "--resume", str(checkpoint)) == 0  # 3 again, and 4
    acc = EventAccumulator(str(logdir))
    acc.Reload()
    for tag in TAGS:
        assert [e.step for e in acc.Scalars(tag)] == [1, 2, 3, 4], tag
    assert train(tmp_path / "straight", "--generations", "4") == 0
    ref = EventAccumulator(str(tmp_path / "straight"))
    ref.Reload()
    assert [e.value for e in acc.Scalars("charts/best_fitness")] == \
        [e.value for e in ref.Scalars("charts/best_fitness")]
