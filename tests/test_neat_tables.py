"""The table engine against the object engine: conversions, distances, speciation, the distributions of
crossover and mutation, structural invariants, checkpoints, and a solved XOR."""

from __future__ import annotations

import copy
import hashlib
import math
import random
from pathlib import Path

import numpy as np
import pytest
import torch
from _genomes import PUBLISHED, make_config, random_genomes

from prosky.neat import Config, Population, activate
from prosky.neat.batched_population import PopulationModule
from prosky.neat.genome import configure_crossover
from prosky.neat.graphs import creates_cycle
from prosky.neat.mutation import mutate
from prosky.neat.tables import GeneTable, TablePopulation, distances
from prosky.neat.tables.distance import Distances
from prosky.neat.tables.gene_table import CONN_FIELDS, EMPTY, NODE_FIELDS
from prosky.neat.tables.population import Member
from prosky.neat.tables.speciation import speciate
from prosky.neat.tables.variation import crossover, mutate_attributes, mutate_structure

XOR = Path(__file__).parent / "data" / "xor.ini"


def gene_dicts(g):
    nodes = {k: (n.bias, n.response, n.activation, n.aggregation, n.time_constant)
             for k, n in g.nodes.items()}
    conns = {k: (c.weight, c.enabled, c.innovation) for k, c in g.connections.items()}
    return nodes, conns


def test_round_trip_keeps_every_gene():
    cfg = make_config()
    genomes = random_genomes(cfg, 20, seed=3)
    t = GeneTable.from_genomes(genomes, cfg.genome)
    for r, g in enumerate(genomes):
        assert gene_dicts(t.genome(r, g.key)) == gene_dicts(g)
    dropped = (int(t.conn_in[0]), int(t.conn_out[0]))
    for r in range(t.rows):  # a key nobody holds any more is dropped, the rest keep their genes
        t.keep_conns(r, t.c_rank[r, : t.c_len[r]] != 0)
    K = t.K
    t.compact()
    assert dropped not in t.conn_rank and t.K == K - 1
    assert sorted(t.conn_rank.values()) == list(range(t.K))
    for r, g in enumerate(genomes):
        _, conns = gene_dicts(g)
        conns.pop(dropped, None)
        assert gene_dicts(t.genome(r, g.key))[1] == conns


def test_distances_equal_genome_distance():
    cfg = make_config()
    genomes = random_genomes(cfg, 15, seed=5)
    t = GeneTable.from_genomes(genomes, cfg.genome)
    d = distances(t, np.arange(15), np.arange(15), cfg.genome)
    ref = np.array([[a.distance(b, cfg.genome) for b in genomes] for a in genomes])
    assert d.shape == (15, 15) and ref.max() > 1.0
    np.testing.assert_allclose(d, ref, rtol=1e-12, atol=1e-12)


def test_distances_from_a_few_rows_equal_genome_distance():
    """Representatives against every genome, the way speciation asks: ``Genome.distance`` still, also
    through one ``Distances`` asked twice, and for genomes that hold no gene of a kind."""
    cfg = make_config()
    genomes = random_genomes(cfg, 30, seed=6)
    genomes[5].connections.clear()
    t = GeneTable.from_genomes(genomes, cfg.genome)
    reps = np.array([4, 17])
    d = distances(t, reps, np.arange(30), cfg.genome)
    ref = np.array([[genomes[a].distance(b, cfg.genome) for b in genomes] for a in reps])
    np.testing.assert_allclose(d, ref, rtol=1e-12, atol=1e-12)
    to_all = Distances(t, np.arange(30), cfg.genome)
    np.testing.assert_array_equal(to_all.of(reps), d)
    np.testing.assert_array_equal(to_all.of([5]), distances(t, [5], np.arange(30), cfg.genome))
    np.testing.assert_allclose(to_all.of([5])[0], [genomes[5].distance(b, cfg.genome) for b in genomes],
                               rtol=1e-12, atol=1e-12)
    assert distances(t, reps, np.arange(0), cfg.genome).shape == (2, 0)


def test_take_compact_equals_take_then_compact():
    """Keys held only by rows not taken are dropped, the others renumbered in order; genes unchanged."""
    cfg = make_config()
    genomes = random_genomes(cfg, 12, seed=4)
    t = GeneTable.from_genomes(genomes, cfg.genome)
    rows = [5, 1, 1, 9, 0]
    expected = t.take(rows)
    expected.compact()
    got = t.take(rows, compact=True)
    assert (got.K, got.N) == (expected.K, expected.N) and got.conn_rank == expected.conn_rank
    assert got.node_rank == expected.node_rank and (got.K, got.N) < (t.K, t.N)  # some keys went
    held = {k for r in rows for k in genomes[r].connections}
    assert set(got.conn_rank) == held
    order = [k for k in t.conn_rank if k in held]  # the surviving keys keep their order
    assert sorted(got.conn_rank, key=got.conn_rank.get) == order
    for r, src in enumerate(rows):
        assert gene_dicts(got.genome(r, 0)) == gene_dicts(expected.genome(r, 0)) == gene_dicts(genomes[src])
        ranks = got.c_rank[r, : got.c_len[r]]
        assert (np.diff(ranks) > 0).all() and (got.c_rank[r, got.c_len[r]:] == EMPTY).all()


def test_variation_on_a_slice_equals_variation_on_row_indices():
    """A slice of rows is bred in place through views, row indices through copies: the same draws give
    the same genes."""
    cfg = make_config()
    t = GeneTable.from_genomes(random_genomes(cfg, 10, seed=9), cfg.genome)
    parents, partners = [3, 3, 7, 0, 9, 2], [8, 1, 7, 5, 4, 6]
    bred = []
    for rows in (slice(0, 6), np.arange(6)):
        kids = t.take(parents + [1, 2])  # two rows that are not bred
        crossover(kids, rows, t.take(partners), np.random.default_rng(5))
        mutate_attributes(kids, rows, cfg.genome, np.random.default_rng(6))
        bred.append([gene_dicts(kids.genome(r, 0)) for r in range(8)])
    assert bred[0] == bred[1]
    assert bred[0][6:] == [gene_dicts(t.genome(r, 0)) for r in (1, 2)]
    assert bred[0][0] != gene_dicts(t.genome(3, 0))
    kids = t.take(parents + [1, 2])  # the partners as rows of t itself: the same genes
    crossover(kids, slice(0, 6), t, np.random.default_rng(5), other_rows=partners)
    mutate_attributes(kids, slice(0, 6), cfg.genome, np.random.default_rng(6))
    assert [gene_dicts(kids.genome(r, 0)) for r in range(8)] == bred[0]
    with pytest.raises(ValueError, match="6 rows against 2 other_rows"):
        crossover(kids, slice(0, 6), t, np.random.default_rng(5), other_rows=[1, 2])
    kids = t.take(parents + [1, 2])
    kids.c_w = np.asfortranarray(kids.c_w)  # whole rows are no view here: the changes are written back
    crossover(kids, slice(0, 6), t.take(partners), np.random.default_rng(5))
    mutate_attributes(kids, slice(0, 6), cfg.genome, np.random.default_rng(6))
    assert [gene_dicts(kids.genome(r, 0)) for r in range(8)] == bred[0]


def evolved_object_population(path, generations: int, pop_size: int, seed: int = 2) -> Population:
    cfg = Config.from_ini(path).with_overrides({"NEAT": {"pop_size": pop_size,
                                                         "no_fitness_termination": True}})
    pop = Population(cfg, seed=seed)
    r = random.Random(seed)
    for _ in range(generations):
        pop.tell([r.random() for _ in pop.ask()])
    return pop


@pytest.mark.parametrize("threshold", [0.5, 1.5, 3.0])
def test_speciation_equals_species_set(threshold):
    """Same old species and representatives, same new genomes: the same partition, reps and new keys."""
    pop = evolved_object_population(PUBLISHED, 8, 40)
    cfg = pop.config.replace(species_set={"compatibility_threshold": threshold})
    genomes = pop.ask()
    r = random.Random(1)
    for g in genomes:
        g.fitness = r.random()
    ref = copy.deepcopy(pop.species)
    ref.config = cfg.species_set
    olds = sorted(ref.species)
    reps = [pop.species.species[sid].representative for sid in olds]
    ours = copy.deepcopy(pop.species)
    t = GeneTable.from_genomes(genomes + reps, cfg.genome)
    keys = np.array([g.key for g in genomes])
    members = [Member(g.key, i) for i, g in enumerate(genomes)]
    new_reps, _ = speciate(t, keys, members, {sid: len(genomes) + j for j, sid in enumerate(olds)},
                           ours, 9, cfg)
    ref.speciate(cfg.genome, {g.key: g for g in genomes}, 9)
    assert ours.genome_to_species == ref.genome_to_species
    assert ours.next_species_key == ref.next_species_key
    assert {sid: int(keys[row]) for sid, row in new_reps.items()} == {
        sid: s.representative.key for sid, s in ref.species.items()}
    assert len(ref.species) >= (2 if threshold < 3 else 1)


def frequencies_of_crossover(p1, p2, n: int, disable_prob: float = 0.75):
    """Per connection key of the fitter parent: (share of weights from the other parent, share enabled),
    from n object-engine children and n table children."""
    cfg = make_config()
    rng = random.Random(0)
    obj_w, obj_en = {}, {}
    for _ in range(n):
        child = type(p1)(0)
        configure_crossover(child, p1, p2, rng, disable_prob)
        for k, c in child.connections.items():
            obj_w[k] = obj_w.get(k, 0) + (c.weight == p2.connections[k].weight if k in p2.connections else 0)
            obj_en[k] = obj_en.get(k, 0) + c.enabled
    t = GeneTable.from_genomes([p1, p2], cfg.genome)
    kids = t.take(np.zeros(n, np.int64))
    crossover(kids, slice(0, n), t, np.random.default_rng(0), other_rows=np.ones(n, np.int64),
              disable_prob=disable_prob)
    tab_w = dict.fromkeys(p1.connections, 0)
    tab_en = dict.fromkeys(p1.connections, 0)
    for r in range(n):
        child = kids.genome(r, 0)
        assert child.connections.keys() == p1.connections.keys()  # only the fitter parent's genes
        for k, c in child.connections.items():
            tab_w[k] += c.weight == p2.connections[k].weight if k in p2.connections else 0
            tab_en[k] += c.enabled
    return obj_w, obj_en, tab_w, tab_en


@pytest.mark.parametrize("disable_prob", [0.75, 0.0])
def test_crossover_frequencies_match_object_engine(disable_prob):
    """neat-python 2.0's `enabled` rule (0.75) and 0.92's (0.0) alike."""
    pop = evolved_object_population(PUBLISHED, 4, 20)
    g = pop.ask()
    p1, p2 = g[0], g[1]
    for c in list(p2.connections.values())[:120]:  # disabled genes on one side, then both
        c.enabled = False
    for c in list(p1.connections.values())[60:90]:
        c.enabled = False
    p1.fitness, p2.fitness = 1.0, 0.0
    n = 4000
    obj_w, obj_en, tab_w, tab_en = frequencies_of_crossover(p1, p2, n, disable_prob)
    assert obj_w.keys() == tab_w.keys() == p1.connections.keys()
    tol = 5 * math.sqrt(0.25 / n) * n  # 5 standard errors of a share near 1/2
    shares = set()
    for k in obj_w:
        assert abs(obj_w[k] - tab_w[k]) <= tol, k
        assert abs(obj_en[k] - tab_en[k]) <= tol, k
        shares.add(round(tab_en[k] / n, 1))
    # disabled in both parents, in one parent (enabled with p = (1 - disable_prob) / 2), in neither
    one = round((1 - disable_prob) / 2, 1)
    assert {0.0, one, 1.0} <= shares


def test_same_parent_twice_copies_it():
    cfg = make_config()
    genomes = random_genomes(cfg, 4, seed=8)
    t = GeneTable.from_genomes(genomes, cfg.genome)
    kids = t.take([2, 2, 2])
    crossover(kids, slice(0, 3), t.take([2, 2, 2]), np.random.default_rng(1))
    for r in range(3):
        assert gene_dicts(kids.genome(r, 0)) == gene_dicts(genomes[2])


def summarise(genomes, base):
    """Mean node genes, connection genes, enabled connections, and |weight change| of the base's genes."""
    nodes = np.mean([len(g.nodes) for g in genomes])
    conns = np.mean([len(g.connections) for g in genomes])
    enabled = np.mean([sum(c.enabled for c in g.connections.values()) for g in genomes])
    dw = np.mean([abs(c.weight - base.connections[k].weight) for g in genomes
                  for k, c in g.connections.items() if k in base.connections])
    bias = np.mean([abs(n.bias - base.nodes[k].bias) for g in genomes for k, n in g.nodes.items()
                    if k in base.nodes])
    return np.array([nodes, conns, enabled, dw, bias])


def test_mutation_distribution_matches_object_engine():
    """Mutating one genome n times: the object engine's and the table engine's outcomes agree on average."""
    cfg = make_config()
    base = random_genomes(cfg, 5, seed=11, max_mutations=20)[4]
    n = 3000
    obj = []
    rng = random.Random(0)
    from prosky.neat.innovation import InnovationTracker

    for _ in range(n):
        g = base.copy()
        mutate(g, cfg.genome, InnovationTracker(global_counter=10_000, next_node_key=1000), rng)
        obj.append(g)
    t = GeneTable.from_genomes([base] * n, cfg.genome)
    nrng = np.random.default_rng(0)
    mutate_structure(t, range(n), cfg.genome, InnovationTracker(global_counter=10_000, next_node_key=1000),
                     nrng)
    mutate_attributes(t, slice(0, n), cfg.genome, nrng)
    tab = [t.genome(r, r) for r in range(n)]
    a, b = summarise(obj, base), summarise(tab, base)
    assert a[0] != summarise([base], base)[0] or a[1] != summarise([base], base)[1]  # mutations happened
    np.testing.assert_allclose(b, a, rtol=0.05)


def check_genome(g, cfg):
    """Feed-forward, every gene's endpoints exist, outputs present."""
    gc = cfg.genome
    assert set(gc.output_key_tuple) <= g.nodes.keys()
    seen = []
    for (i, o) in g.connections:
        assert (i in gc.input_key_tuple or i in g.nodes) and o in g.nodes
        assert not creates_cycle(seen, (i, o))
        seen.append((i, o))


def test_evolved_tables_stay_valid_and_compile_like_their_genomes():
    cfg = make_config().replace(neat={"pop_size": 40})
    tp = TablePopulation(cfg, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(25):
        nodes, _ = tp.sizes()
        tp.tell((np.array(nodes) + rng.random(len(nodes))).tolist())  # reward size: hidden nodes grow
    rows = tp.ask()
    genomes = [tp.genome(i) for i in range(len(rows))]
    assert np.mean([len(g.nodes) for g in genomes]) > cfg.genome.num_outputs + 2
    for g in genomes:
        check_genome(g, cfg)
    assert len({g.key for g in genomes}) == len(genomes)
    x = torch.randn(len(rows), 3, cfg.genome.num_inputs, dtype=torch.float64)
    a = PopulationModule(rows, cfg, dtype=torch.float64)
    b = PopulationModule(genomes, cfg, dtype=torch.float64)
    assert a.capacities == b.capacities
    torch.testing.assert_close(a(x), b(x), rtol=1e-12, atol=1e-12)
    for p in (0, 7):  # and the per-node reference
        ref = [activate(genomes[p], cfg, x[p, e].tolist()) for e in range(3)]
        torch.testing.assert_close(a(x)[p], torch.tensor(ref, dtype=torch.float64), rtol=1e-9, atol=1e-9)


def size_fitness(tp):
    """A deterministic fitness from each genome's size (ties broken by position)."""
    nodes, conns = tp.sizes()
    return [(n * 7 + c * 3) % 11 + 0.01 * i for i, (n, c) in enumerate(zip(nodes, conns, strict=True))]


def test_checkpoint_resume_equals_uninterrupted(tmp_path):
    cfg = Config.from_ini(PUBLISHED).replace(neat={"pop_size": 30})
    fit = size_fitness

    a = TablePopulation(cfg, seed=4)
    for _ in range(4):
        a.tell(fit(a))
    a.save(tmp_path / "ckpt")
    b = TablePopulation.restore(tmp_path / "ckpt")
    for _ in range(4):
        a.tell(fit(a))
        b.tell(fit(b))
    assert a.generation == b.generation == 8
    assert np.array_equal(a.keys, b.keys)
    for i in range(len(a.keys)):
        assert gene_dicts(a.genome(i)) == gene_dicts(b.genome(i))
    assert a.species.genome_to_species == b.species.genome_to_species
    assert gene_dicts(a.best_genome) == gene_dicts(b.best_genome)


DENSE_CHECKPOINT = Path(__file__).parent / "data" / "table_checkpoint_dense_layout.ckpt"
#: The dense layout (one column per gene key, commit d473bc2) wrote DENSE_CHECKPOINT: the published
#: config at pop 6, seed 5, after 5 generations of size_fitness. 3 more generations there ended in
#: generation 8 with this digest of every genome's genes and the species.
DENSE_DIGEST = "a1aae9501b5193ecf984650d60c9964f0822644ed19dd0482d16b0ce614b5f0e"


def population_digest(tp) -> str:
    h = hashlib.sha256()
    for g in tp.genomes():
        nodes = sorted((k, n.bias, n.response, n.activation, n.aggregation, n.time_constant)
                       for k, n in g.nodes.items())
        conns = sorted((k, c.weight, c.enabled, c.innovation) for k, c in g.connections.items())
        h.update(repr((g.key, nodes, conns)).encode())
    h.update(repr(sorted(tp.species.genome_to_species.items())).encode())
    return h.hexdigest()


def test_dense_layout_checkpoint_resumes_the_same_run():
    """A checkpoint of the earlier dense layout is packed on load and breeds what the dense engine bred."""
    tp = TablePopulation.restore(DENSE_CHECKPOINT)
    t = tp.table
    assert not hasattr(t, "c_on") and t.c_len.shape == (t.rows,) and tp.generation == 5
    for r in range(t.rows):
        assert (np.diff(t.c_rank[r, : t.c_len[r]]) > 0).all()
    for _ in range(3):
        tp.tell(size_fitness(tp))
    assert tp.generation == 8 and population_digest(tp) == DENSE_DIGEST


def test_solves_xor():
    cfg = Config.from_ini(XOR)
    xs, ys = [(0.0, 0.0), (0.0, 1.0), (1.0, 0.0), (1.0, 1.0)], [0.0, 1.0, 1.0, 0.0]

    def fitness(rows, tp):
        out = []
        for i in range(len(rows)):
            g = tp.genome(i)
            out.append(4.0 - sum((activate(g, cfg, list(x))[0] - y) ** 2 for x, y in zip(xs, ys,
                                                                                               strict=True)))
        return out

    solved = 0
    for seed in range(3):
        tp = TablePopulation(cfg, seed=seed)
        while not tp.done and tp.generation < 300:
            tp.tell(fitness(tp.ask(), tp))
        solved += tp.done and tp.best_genome.fitness >= cfg.neat.fitness_threshold
    assert solved >= 2  # neat-python's XOR example solves in ~100 generations


def test_structural_mutations_when_rows_are_full():
    """A new node or connection gene in a row without a free slot widens the arrays mid-mutation."""
    cfg = make_config()
    genomes = random_genomes(cfg, 3, seed=2)
    t = GeneTable.from_genomes(genomes, cfg.genome)
    from prosky.neat.innovation import InnovationTracker
    from prosky.neat.tables.variation import add_connection, add_node

    tracker = InnovationTracker(global_counter=10_000, next_node_key=5000)
    rng = np.random.default_rng(3)
    grew = 0
    for _ in range(200):
        for fields, lens in ((CONN_FIELDS, t.c_len), (NODE_FIELDS, t.n_len)):  # no free slot left
            for f in fields:
                setattr(t, f, getattr(t, f)[:, : lens.max()].copy())
        width = t.n_rank.shape[1], t.c_rank.shape[1]
        key = add_node(t, 0, cfg.genome, tracker, rng)
        add_connection(t, 1, cfg.genome, tracker, rng)
        grew += (t.n_rank.shape[1], t.c_rank.shape[1]) != width
        if key is not None:
            g = t.genome(0, 0)
            assert g.nodes[key].bias == 0.0
            check_genome(g, cfg)
    assert grew > 50
    for r in range(3):
        check_genome(t.genome(r, r), cfg)


def test_reporters_work_with_the_table_engine():
    import io

    from prosky.neat import StatisticsReporter, StdOutReporter

    cfg = Config.from_ini(PUBLISHED).replace(neat={"pop_size": 20})
    tp = TablePopulation(cfg, seed=0)
    out = io.StringIO()
    stats = StatisticsReporter()
    tp.add_reporter(StdOutReporter(True, stream=out))
    tp.add_reporter(stats)
    rng = np.random.default_rng(0)
    values = [rng.random(20).tolist() for _ in range(3)]
    for v in values:
        tp.tell(v)
    text = out.getvalue()
    assert "Running generation 2" in text and "Mean genetic distance" in text
    assert [g.fitness for g in stats.most_fit_genomes] == [max(v) for v in values]
    assert stats.get_fitness_mean() == pytest.approx([sum(v) / 20 for v in values])


def test_a_negative_genome_index_counts_from_the_end():
    """genome(-1) is the last genome, genes and all, as rows[-1] is (the table's rows past the population
    hold a bred-away genome's genes); an index past either end names the range."""
    cfg = Config.from_ini(PUBLISHED).replace(neat={"pop_size": 12})
    tp = TablePopulation(cfg, seed=1)
    tp.tell([float(i) for i in range(12)])  # a bred generation: spare rows hold the old genes

    def genes(g):
        return g.key, sorted(g.nodes), sorted((k, c.weight, c.enabled) for k, c in g.connections.items())

    assert genes(tp.genome(-1)) == genes(tp.genome(11)) == genes(tp.ask()[-1])
    for bad in (12, -13, 1.0, True):
        with pytest.raises(IndexError, match=r"i: must be a genome index in \[-12, 11\]"):
            tp.genome(bad)


def test_ask_rows_iterate_as_genomes_and_run_works():
    """ask() of the table engine reads like the object engine's list: len, iteration and indexing give
    genomes, so Population.run's evaluate(genomes) contract holds; elites keep their fitness and come
    before their species' children, as in the object engine."""
    cfg = Config.from_ini(PUBLISHED).replace(neat={"pop_size": 12})
    tp = TablePopulation(cfg, seed=1)
    rows = tp.ask()
    assert len(rows) == len(list(rows)) == 12
    assert [g.key for g in rows] == tp.keys.tolist() and rows[3].key == int(tp.keys[3])
    seen: list[float] = []

    def enabled_connections(gs) -> list[float]:
        scores = [float(sum(c.enabled for c in g.connections.values())) for g in gs]
        seen.extend(scores)
        return scores

    best = tp.run(enabled_connections, 3)
    # the best genome ever evaluated, with the genes that scored it
    assert tp.generation == 3 and best.fitness == max(seen)
    assert sum(c.enabled for c in best.connections.values()) == best.fitness
    elites = [m for m in tp.members if m.fitness is not None]
    assert len(elites) >= cfg.reproduction.elitism
    assert [m.key for m in tp.members[: len(elites)]] == [m.key for m in elites]  # one species: elites first


def test_rank_index_binary_search_equals_the_map(monkeypatch):
    """Past ``_MAP_CELLS`` a ``RankIndex`` binary-searches instead of building a map: the same cells,
    absent ranks and empty slots included, and so the same children."""
    import prosky.neat.tables.gene_table as gene_table

    cfg = make_config()
    t = GeneTable.from_genomes(random_genomes(cfg, 12, seed=13), cfg.genome)
    rows = np.array([7, 2, 2, 11, 0])
    rng = np.random.default_rng(0)
    slot = rng.integers(len(rows), size=(40, 1))
    ranks = np.concatenate([rng.integers(t.K, size=(40, 30)), np.full((40, 2), EMPTY)], axis=1)
    by_map = gene_table.conn_index(t, rows)
    assert by_map.map is not None
    expected = by_map.cells(slot, ranks)
    assert (expected >= 0).any() and (expected < 0).any()
    held = expected[expected >= 0]
    assert (t.c_rank.reshape(-1)[held] == ranks[expected >= 0]).all()  # a cell holds the rank asked
    bred = []
    for cells in (None, 0):
        if cells is not None:
            monkeypatch.setattr(gene_table, "_MAP_CELLS", cells)
            by_search = gene_table.conn_index(t, rows)
            assert by_search.map is None
            np.testing.assert_array_equal(by_search.cells(slot, ranks), expected)
        kids = t.take([3, 3, 7, 0, 9, 2])
        crossover(kids, slice(0, 6), t, np.random.default_rng(5), other_rows=[8, 1, 7, 5, 4, 6])
        bred.append([gene_dicts(kids.genome(r, 0)) for r in range(6)])
    assert bred[0] == bred[1]


def test_rows_without_slots_still_breed():
    """A table whose rows hold no gene and no free slot: crossover and attribute mutation are no-ops
    (they read and write nothing), and a take gives every row a slot again."""
    cfg = make_config()
    t = GeneTable.for_config(2, cfg.genome, conn_cap=0, node_cap=0)
    rng = np.random.default_rng(0)
    mutate_attributes(t, slice(0, 2), cfg.genome, rng)
    mutate_attributes(t, np.array([1, 0]), cfg.genome, rng)
    crossover(t, slice(0, 2), t, rng, [1, 0])
    assert [len(t.genome(r, r).connections) for r in range(2)] == [0, 0]
    kids = t.take([0, 1, 1], spare=0)
    assert kids.c_rank.shape == (3, 1) and kids.n_rank.shape == (3, 1)


def enabled_share(engine, disable_prob: float, generations: int = 25, seed: int = 3) -> float:
    """Share of connection genes enabled after `generations` of random fitness, published config."""
    cfg = Config.from_ini(PUBLISHED).with_overrides({
        "NEAT": {"pop_size": 30, "no_fitness_termination": True},
        "DefaultGenome": {"enabled_crossover_disable_prob": disable_prob}})
    pop = engine(cfg, seed=seed)
    r = random.Random(seed)
    for _ in range(generations):
        pop.tell([r.random() for _ in range(len(pop.ask()))])
    genomes = pop.genomes() if isinstance(pop, TablePopulation) else list(pop.ask())
    genes = [c.enabled for g in genomes for c in g.connections.values()]
    return sum(genes) / len(genes)


@pytest.mark.parametrize("engine", [TablePopulation, Population])
def test_both_engines_follow_the_configured_enabled_rule(engine):
    """0.92's rule (0) keeps far more genes enabled than 2.0's (0.75), where disabled copies spread
    (measured ad hoc at 40 generations: 81% against 32%)."""
    old, new = enabled_share(engine, 0.75), enabled_share(engine, 0.0)
    assert new > old + 0.2, (old, new)
