"""Spawn allocation, stagnation and speciation on small hand-computed cases."""

import random
from pathlib import Path

import pytest

from prosky.neat import Config, Genome, NodeGene
from prosky.neat.reporting import ReporterSet
from prosky.neat.reproduction import adjust_spawn_exact, compute_spawn
from prosky.neat.sections import SpeciesSetConfig, StagnationConfig
from prosky.neat.species import Species, SpeciesSet
from prosky.neat.stagnation import Stagnation

XOR = Path(__file__).parent / "data" / "xor.ini"


def test_compute_spawn_hand_computed():
    # af_sum = 1.5; targets max(2, af/1.5*50) = 2, 16.67, 33.33; half-way steps from 10, 20, 20:
    # -4 -> 6, round(-1.67) = -2 -> 18, round(6.67) = 7 -> 27; total 51, norm 50/51 -> 6, 18, 26
    assert compute_spawn([0.0, 0.5, 1.0], [10, 20, 20], 50, 2) == [6, 18, 26]
    # all adjusted fitness zero: every target is min_species_size
    assert compute_spawn([0.0, 0.0], [3, 1], 10, 1) == [7, 3]
    # targets 5 and 1: d = +2 -> 3; d = -1.5, round(-1.5) = -2 (banker's rounding) -> 2
    assert compute_spawn([1.0, 0.0], [1, 4], 5, 1) == [3, 2]
    # |d| = 0.5 rounds to 0 but still moves one step (2 -> 1); norm 3/2, round(1.5) = 2 each
    assert compute_spawn([0.0, 0.0], [1, 2], 3, 1) == [2, 2]


def test_compute_spawn_matches_neat_python():
    neat = pytest.importorskip("neat")
    rng = random.Random(0)
    for _ in range(300):
        n = rng.randint(1, 8)
        af = [rng.random() * rng.choice([0, 1]) for _ in range(n)]
        sizes = [rng.randint(1, 40) for _ in range(n)]
        pop, min_size = rng.randint(n * 2, 300), rng.randint(1, 2)
        assert compute_spawn(af, sizes, pop, min_size) == \
            neat.DefaultReproduction.compute_spawn(af, sizes, pop, min_size)


def test_adjust_spawn_exact():
    assert adjust_spawn_exact([5, 5, 5], 12, 2) == [4, 4, 4]
    assert adjust_spawn_exact([3, 1, 2], 9, 1) == [4, 2, 3]  # extras to the smallest first
    # needs several rounds of trimming; neat-python 2.0.0 gives up after one round and raises
    assert adjust_spawn_exact([2, 2, 9], 10, 2) == [2, 2, 6]
    with pytest.raises(ValueError):
        adjust_spawn_exact([2, 2, 2], 5, 2)
    rng = random.Random(1)
    for _ in range(500):
        n = rng.randint(1, 20)
        min_size = rng.randint(1, 3)
        pop = rng.randint(n * min_size, 400)
        amounts = [rng.randint(min_size, 60) for _ in range(n)]
        out = adjust_spawn_exact(amounts, pop, min_size)
        assert sum(out) == pop and min(out) >= min_size


def test_neat_python_adjust_gives_up_where_ours_succeeds():
    neat = pytest.importorskip("neat")
    with pytest.raises(RuntimeError):
        neat.DefaultReproduction._adjust_spawn_exact(None, [2, 2, 9], 10, 2)


def _genome(key, fitness, bias=0.0):
    g = Genome(key)
    g.nodes = {0: NodeGene(0, bias, 1.0, "sigmoid", "sum")}
    g.fitness = fitness
    return g


def _species_set(groups, generation=0):
    ss = SpeciesSet(SpeciesSetConfig(compatibility_threshold=3.0))
    for sid, fits in groups.items():
        s = Species(sid, generation)
        s.members = {k: _genome(k, f) for k, f in fits.items()}
        ss.species[sid] = s
    return ss


def test_stagnation_and_species_elitism():
    stag = Stagnation(StagnationConfig(species_fitness_func="max", max_stagnation=2, species_elitism=1))
    ss = _species_set({1: {1: 1.0, 2: 3.0}, 2: {3: 5.0}, 3: {4: 2.0}})
    out = stag.update(ss, 0)
    assert [sid for sid, _, _ in out] == [3, 1, 2]  # ascending species fitness
    assert [s.fitness for _, s, _ in out] == [2.0, 3.0, 5.0]
    assert not any(st for *_, st in out)
    stag.update(ss, 1)
    out = stag.update(ss, 2)  # nobody improved since generation 0
    assert [(sid, st) for sid, _, st in out] == [(3, True), (1, True), (2, False)]  # fittest protected
    ss.species[3].members[4].fitness = 9.0
    out = stag.update(ss, 3)
    assert dict((sid, st) for sid, _, st in out) == {1: True, 2: True, 3: False}
    mean_stag = Stagnation(StagnationConfig(species_fitness_func="mean"))
    assert mean_stag.update(_species_set({1: {1: 1.0, 2: 3.0}}), 0)[0][1].fitness == 2.0


def test_speciation_hand_computed():
    cfg = Config.from_ini(XOR)
    ss = SpeciesSet(SpeciesSetConfig(compatibility_threshold=1.0))
    # genomes differ only in output bias; distance = |db| * 0.5 (one matching node)
    pop = {k: _genome(k, 0.0, bias=b) for k, b in [(1, 0.0), (2, 1.0), (3, 5.0), (4, 1.9), (5, 5.5)]}
    ss.speciate(cfg.genome, pop, 0, ReporterSet())
    # 1 founds s1; 2 (d=0.5) joins; 3 (d=2.5) founds s2; 4: d(1)=0.95 < d(3)=1.55 -> s1; 5: d(3)=0.25 -> s2
    assert {sid: list(s.members) for sid, s in ss.species.items()} == {1: [1, 2, 4], 2: [3, 5]}
    assert ss.get_species_id(5) == 2
    # next generation: new representative = closest genome to the old one, then the rest
    nxt = {k: _genome(k, 0.0, bias=b) for k, b in [(6, 5.2), (7, 0.1), (8, 10.0), (9, 0.4)]}
    ss.speciate(cfg.genome, nxt, 1, ReporterSet())
    assert ss.species[1].representative.key == 7 and ss.species[2].representative.key == 6
    assert {sid: list(s.members) for sid, s in ss.species.items()} == {1: [7, 9], 2: [6], 3: [8]}
    assert ss.species[3].created == 1
