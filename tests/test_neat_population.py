"""Population ask/tell: exact size, termination, reporters, reproducibility, checkpoints, XOR."""

import math
import os
import pickle
import random
import statistics
from pathlib import Path

import pytest
import torch

from prosky.neat import (
    CompleteExtinctionException,
    Config,
    Population,
    Reporter,
    StatisticsReporter,
    StdOutReporter,
    activate,
)

XOR = Path(__file__).parent / "data" / "xor.ini"
XOR_CASES = [((0.0, 0.0), 0.0), ((0.0, 1.0), 1.0), ((1.0, 0.0), 1.0), ((1.0, 1.0), 0.0)]


def xor_config(**neat) -> Config:
    return Config.from_ini(XOR).with_overrides({"NEAT": neat}) if neat else Config.from_ini(XOR)


def xor_fitness(genomes, config):
    return [4.0 - sum((activate(g, config, x)[0] - y) ** 2 for x, y in XOR_CASES) for g in genomes]


def snapshot(pop: Population):
    """Everything that defines a generation, as comparable plain data."""
    return [(g.key, g.fitness, dict(g.nodes), dict(g.connections)) for g in pop.ask()]


def test_ask_tell_basics_and_done():
    cfg = xor_config(pop_size=20)
    pop = Population(cfg, seed=0)
    genomes = pop.ask()
    assert len(genomes) == 20 and genomes == pop.ask() and pop.generation == 0
    assert list(pop.population.values()) == genomes
    pop.tell([1.0] * 20)
    assert pop.generation == 1 and not pop.done and pop.best_genome.fitness == 1.0
    genomes = pop.ask()
    fits = [0.5] * 20
    fits[3] = 3.95
    pop.tell(fits)
    assert pop.done and pop.generation == 1
    assert pop.best_genome.key == genomes[3].key and pop.best_genome.fitness == 3.95
    with pytest.raises(RuntimeError):
        pop.tell(fits)


def test_bad_fitness_raises_naming_the_genome():
    pop = Population(xor_config(pop_size=10), seed=0)
    genomes = pop.ask()
    for bad in (math.nan, math.inf, -math.inf, "x", None):
        fits = [1.0] * 10
        fits[4] = bad
        with pytest.raises(ValueError, match=f"genome {genomes[4].key}"):
            pop.tell(fits)
    assert all(g.fitness is None for g in genomes)  # nothing recorded
    with pytest.raises(ValueError, match="9 fitnesses for 10 genomes"):
        pop.tell([1.0] * 9)
    # neat-python's habit of a {key: fitness} mapping would read the keys as fitnesses: refused, as are
    # things that are no sequence
    for bad, words in (({g.key: 1.0 for g in genomes}, "a mapping"), (None, "NoneType"), (1.0, "float"),
                       ((1.0 for _ in genomes), "generator")):
        with pytest.raises(TypeError, match=f"fitnesses: expected a sequence of 10 numbers .*{words}"):
            pop.tell(bad)
    assert all(g.fitness is None for g in genomes)


@pytest.mark.parametrize("engine", ["objects", "tables"])
def test_config_and_seed_are_checked_by_name(engine, tmp_path):
    import numpy as np

    from prosky.neat.tables import TablePopulation

    cls = Population if engine == "objects" else TablePopulation
    cfg = xor_config(pop_size=10)
    with pytest.raises(TypeError, match="config: expected a prosky.neat.Config"):
        cls("config.ini")
    for bad in (-1, 1.5, "abc", True, 2**63):
        with pytest.raises(ValueError, match="seed: must be None or an integer"):
            cls(cfg, seed=bad)
    seeded = cls(cfg, seed=np.int64(3))
    assert seeded.seed == 3 and type(seeded.seed) is int
    with pytest.raises(ValueError, match="seed: must lie in"):
        cfg.replace(neat={"seed": -1})
    # the fitnesses may come as any sequence: a tuple, a numpy array, a tensor
    rows = seeded.ask()
    for fits in (tuple([1.0] * 10), np.ones(10), torch.ones(10)):
        seeded.tell(fits)
        rows = seeded.ask()
    assert seeded.generation == 3 and len(rows) == 10
    # a checkpoint into a folder not there yet, and a file that is none
    pop = cls(cfg, seed=0)
    pop.save(tmp_path / "new" / "ck.pkl")
    assert cls.restore(tmp_path / "new" / "ck.pkl").seed == 0
    junk = tmp_path / "junk.pkl"
    junk.write_text("not a pickle")
    with pytest.raises(ValueError, match="is not a prosky NEAT checkpoint"):
        cls.restore(junk)
    junk.write_bytes(b"\x80\x09")  # a pickle protocol no Python writes: pickle's ValueError, with the path
    with pytest.raises(ValueError, match="junk.pkl is not a prosky NEAT checkpoint.*unsupported pickle"):
        cls.restore(junk)
    # damaged pickles on which the unpickler itself fails (not with UnpicklingError): with the path too
    saved = (tmp_path / "new" / "ck.pkl").read_bytes()
    for damaged, raised in ((b"\x80\x04X\x02\x00\x00\x00\xff\xfe.", "UnicodeDecodeError"),  # no UTF-8
                            (b"\x80\x04\x8e" + b"\xff" * 8 + b".", "OverflowError"),  # bytes past any size
                            (saved.replace(b"prosky.neat.", b"prosky.neax."), "ModuleNotFoundError")):
        junk.write_bytes(damaged)
        with pytest.raises(ValueError, match=f"junk.pkl is not a prosky NEAT checkpoint.*{raised}"):
            cls.restore(junk)
    with pytest.raises(IsADirectoryError, match="is a folder"):
        pop.save(tmp_path)
    with pytest.raises(ValueError, match="path: give the checkpoint a file name"):
        pop.save("")
    # a class's own error while unpickling (a Random's state damaged, say) is named, with the path, and
    # chained as the cause
    broken = tmp_path / "broken.pkl"
    broken.write_bytes(pickle.dumps({"format": "prosky.neat.checkpoint/1", "population": FailsToLoad()}))
    rebuild = "rebuild \\(RuntimeError: a bug in __setstate__\\)"
    with pytest.raises(ValueError, match=f"broken.pkl is not a prosky NEAT checkpoint .* that can be "
                                         f"restored: .*fail to {rebuild}") as e:
        cls.restore(broken)
    assert isinstance(e.value.__cause__, RuntimeError)


class FailsToLoad:
    """Pickles fine, raises on load (as a bug in a class's __setstate__ would)."""

    def __getstate__(self):
        return {"x": 1}

    def __setstate__(self, state):
        raise RuntimeError("a bug in __setstate__")


def test_the_table_engine_checks_fitnesses_as_the_object_engine():
    from prosky.neat.tables import TablePopulation

    pop = TablePopulation(xor_config(pop_size=10), seed=0)
    rows = pop.ask()
    with pytest.raises(TypeError, match="fitnesses: expected a sequence of 10 numbers .*a mapping"):
        pop.tell({int(k): 1.0 for k in rows.keys})


@pytest.mark.parametrize("criterion,fits,done", [
    ("max", [0.0, 2.0, 0.0, 0.0], True), ("min", [0.0, 2.0, 2.0, 2.0], False),
    ("min", [2.0, 2.0, 2.0, 2.0], True), ("mean", [2.0, 2.0, 2.0, 1.0], False),
    ("mean", [2.0, 2.0, 2.0, 2.0], True)])
def test_fitness_criterion(criterion, fits, done):
    cfg = xor_config(pop_size=4, fitness_criterion=criterion, fitness_threshold=2.0)
    cfg = cfg.with_overrides({"DefaultReproduction": {"elitism": 1, "min_species_size": 1}})
    pop = Population(cfg, seed=0)
    pop.tell(fits)
    assert pop.done is done


def test_no_fitness_termination_runs_all_generations():
    cfg = xor_config(pop_size=10, no_fitness_termination=True, fitness_threshold=-100.0)
    pop = Population(cfg, seed=0)
    best = pop.run(lambda gs: [1.0] * len(gs), 4)
    assert pop.generation == 4 and not pop.done and best is pop.best_genome
    with pytest.raises(ValueError):
        pop.run(lambda gs: [1.0] * len(gs))


class Recorder(Reporter):
    def __init__(self):
        self.events = []

    def start_generation(self, generation):
        self.events.append(("start", generation))

    def post_evaluate(self, config, population, species_set, best_genome):
        self.events.append(("post_evaluate", len(population)))

    def post_reproduction(self, config, population, species_set):
        self.events.append(("post_reproduction", len(population)))

    def end_generation(self, config, population, species_set):
        self.events.append(("end", len(population)))

    def found_solution(self, config, generation, best):
        self.events.append(("found", generation))

    def complete_extinction(self):
        self.events.append(("extinct",))

    def species_stagnant(self, sid, species):
        self.events.append(("stagnant", sid))


def test_reporter_hooks_in_neat_python_order(capsys):
    pop = Population(xor_config(pop_size=12), seed=0)
    rec, stats = Recorder(), StatisticsReporter()
    for r in (rec, stats, StdOutReporter(True)):
        pop.add_reporter(r)
    pop.tell([1.0] * 12)
    pop.ask()
    pop.tell([4.0] * 12)
    assert rec.events == [("start", 0), ("post_evaluate", 12), ("post_reproduction", 12), ("end", 12),
                          ("start", 1), ("post_evaluate", 12), ("found", 1)]
    assert stats.get_fitness_mean() == [1.0, 4.0] and stats.best_genome().fitness == 4.0
    assert "Running generation 1" in capsys.readouterr().out


def test_library_never_prints(capsys):
    pop = Population(xor_config(pop_size=30), seed=1)
    pop.run(lambda gs: xor_fitness(gs, pop.config), 3)
    assert capsys.readouterr() == ("", "")


def test_complete_extinction():
    base = Config.from_ini(XOR).with_overrides({
        "NEAT": {"pop_size": 10}, "DefaultStagnation": {"max_stagnation": 1, "species_elitism": 0}})
    pop = Population(base, seed=0)
    pop.tell([1.0] * 10)
    with pytest.raises(CompleteExtinctionException):
        pop.tell([1.0] * 10)
    pop = Population(base.with_overrides({"NEAT": {"reset_on_extinction": True}}), seed=0)
    rec = Recorder()
    pop.add_reporter(rec)
    pop.tell([1.0] * 10)
    pop.tell([1.0] * 10)
    assert ("extinct",) in rec.events and len(pop.ask()) == 10 and pop.generation == 2


def test_pop_size_exact_for_500_generations_with_many_species():
    cfg = Config.from_ini(XOR).with_overrides({
        "NEAT": {"pop_size": 60, "no_fitness_termination": True},
        "DefaultSpeciesSet": {"compatibility_threshold": 1.0},
        "DefaultStagnation": {"max_stagnation": 15}})
    pop = Population(cfg, seed=0)
    culls = []
    rec = Recorder()
    rec.info = lambda msg: culls.append(msg) if msg.startswith("Culled") else None
    pop.add_reporter(rec)
    rng = random.Random(0)
    counts = []
    for _ in range(500):
        genomes = pop.ask()
        assert len(genomes) == 60 and len({g.key for g in genomes}) == 60
        pop.tell([rng.random() for _ in genomes])
        assert len(pop.population) == 60
        assert sum(len(s.members) for s in pop.species.species.values()) == 60
        counts.append(len(pop.species.species))
    assert statistics.mean(counts) >= 15  # genuinely many species
    assert culls  # and the "more species than room" branch was exercised


def _run(seed, generations, cfg):
    pop = Population(cfg, seed=seed)
    history = []
    for _ in range(generations):
        genomes = pop.ask()
        pop.tell(xor_fitness(genomes, cfg))
        history.append(snapshot(pop))
    return pop, history


def test_seeded_runs_are_reproducible():
    cfg = xor_config(pop_size=60, no_fitness_termination=True)
    a, ha = _run(3, 6, cfg)
    b, hb = _run(3, 6, cfg)
    assert ha == hb and a.innovation == b.innovation
    c, hc = _run(4, 6, cfg)
    assert hc != ha


def test_checkpoint_resume_equals_uninterrupted_run(tmp_path):
    cfg = xor_config(pop_size=150, no_fitness_termination=True)
    straight, history = _run(7, 10, cfg)

    pop = Population(cfg, seed=7)
    resumed_history = []
    for _ in range(5):
        pop.tell(xor_fitness(pop.ask(), cfg))
        resumed_history.append(snapshot(pop))
    path = tmp_path / "neat.ckpt"
    pop.save(path)
    pop.save(path)  # overwriting is atomic too
    assert [p.name for p in tmp_path.iterdir()] == ["neat.ckpt"]  # no temp files left
    del pop
    pop = Population.restore(path)
    assert pop.generation == 5 and pop.config == cfg
    for _ in range(5):
        pop.tell(xor_fitness(pop.ask(), cfg))
        resumed_history.append(snapshot(pop))
    assert resumed_history == history
    assert pop.best_genome.fitness == straight.best_genome.fitness
    assert pop.innovation == straight.innovation
    assert pop.rng.getstate() == straight.rng.getstate()
    assert sorted(pop.species.species) == sorted(straight.species.species)


def test_restore_rejects_other_files(tmp_path):
    p = tmp_path / "x.ckpt"
    import pickle

    p.write_bytes(pickle.dumps({"not": "a checkpoint"}))
    with pytest.raises(ValueError, match="not a prosky NEAT checkpoint"):
        Population.restore(p)


def test_xor_solved_in_at_least_9_of_10_seeds():
    cfg = xor_config()
    solved_at = []
    for seed in range(10):
        pop = Population(cfg, seed=seed)
        best = pop.run(lambda gs: xor_fitness(gs, cfg), 300)
        if pop.done:
            assert best.fitness >= 3.9
            solved_at.append(pop.generation)
    assert len(solved_at) >= 9, solved_at


def test_seed_defaults_to_config_seed():
    cfg = xor_config(pop_size=20, seed=5)
    assert snapshot(Population(cfg)) == snapshot(Population(cfg, seed=5))
    assert Population(xor_config(pop_size=20)).seed == 0


def test_reproducible_across_processes_and_hash_seeds():
    import subprocess
    import sys

    code = (
        "import hashlib, random\n"
        "from prosky.neat import Config, Population\n"
        f"cfg = Config.from_ini({str(XOR)!r}).with_overrides({{'NEAT': {{'pop_size': 80}},"
        " 'DefaultGenome': {'activation_options': ['sigmoid', 'tanh', 'relu'],"
        " 'activation_mutate_rate': 0.3}})\n"
        "pop = Population(cfg, seed=11); r = random.Random(0)\n"
        "for _ in range(8):\n"
        "    gs = pop.ask(); pop.tell([r.random() for _ in gs])\n"
        "state = repr([(g.key, g.nodes, g.connections) for g in pop.ask()])\n"
        "print(hashlib.sha256(state.encode()).hexdigest())\n"
    )
    root = str(Path(__file__).resolve().parents[1])
    outs = set()
    for hash_seed in ("0", "1", "12345"):
        env = dict(os.environ, PYTHONHASHSEED=hash_seed, PYTHONPATH=root)
        res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                             check=True, cwd=root)
        outs.add(res.stdout.strip())
    assert len(outs) == 1
