"""The engine's inlined hot loops equal their plain definitions draw for draw.

Crossover, connection mutation (with ``random.Random.gauss`` inlined) and genetic distance are
written as tight loops for speed; here each is checked against a straightforward reference
built from the gene methods (``ConnectionGene.crossover``, ``FloatAttr.mutate``,
``NodeGene.distance`` ...): same results, bit for bit, and the same RNG state afterwards.
"""

import gc
import random
from pathlib import Path

import pytest

from prosky.neat import Config, ConnectionGene, Genome, NodeGene, Population
from prosky.neat.genome import configure_crossover
from prosky.neat.innovation import InnovationTracker
from prosky.neat.mutation import MutationPlan, _mutate_connections, mutate
from prosky.neat.population import _gc_paused

XOR = Path(__file__).parent / "data" / "xor.ini"
PUBLISHED = Path(__file__).resolve().parents[1] / "prosky" / "data" / "prosky-published.ini"

RULE_VARIANTS = [
    {},
    {"weight_init_type": "uniform"},
    {"weight_replace_rate": 0.0},
    {"weight_mutate_rate": 0.0, "weight_replace_rate": 0.0},
    {"weight_mutate_rate": 0.0, "weight_replace_rate": 0.5, "weight_init_mean": 1.0,
     "weight_init_stdev": 3.0, "weight_max_value": 2.0, "weight_min_value": -0.5},
    {"weight_mutate_power": 40.0, "weight_max_value": 1.0, "weight_min_value": -1.0},
    {"enabled_mutate_rate": 0.0},
    {"enabled_mutate_rate": 0.3, "enabled_rate_to_true_add": 0.4, "enabled_rate_to_false_add": 0.1},
]


def evolved_genomes(path: Path, generations: int = 6, pop_size: int = 30) -> list[Genome]:
    cfg = Config.from_ini(path).with_overrides({"NEAT": {"pop_size": pop_size,
                                                         "no_fitness_termination": True}})
    pop = Population(cfg, seed=4)
    r = random.Random(0)
    for _ in range(generations):
        pop.tell([r.random() for _ in pop.ask()])
    genomes = pop.ask()
    for g in genomes:
        g.fitness = r.random()
    return genomes


def reference_mutate_connections(genome: Genome, plan: MutationPlan, rng: random.Random) -> None:
    for cg in genome.connections.values():
        cg.weight = plan.weight.mutate(cg.weight, rng)
        cg.enabled = plan.enabled.mutate(cg.enabled, rng)


@pytest.mark.parametrize("variant", RULE_VARIANTS)
@pytest.mark.parametrize("spare", [False, True])
def test_inlined_connection_mutation_equals_gene_rules(variant, spare):
    cfg = Config.from_ini(XOR).with_overrides({"DefaultGenome": variant})
    plan = MutationPlan.of(cfg.genome)
    for seed, g in enumerate(evolved_genomes(PUBLISHED, generations=2, pop_size=6)):
        fast, slow = g.copy(), g.copy()
        r1, r2 = random.Random(seed), random.Random(seed)
        if spare:  # a gauss value already waiting in the generator
            r1.gauss()
            r2.gauss()
        _mutate_connections(fast, plan, r1)
        reference_mutate_connections(slow, plan, r2)
        assert list(fast.connections.items()) == list(slow.connections.items())
        assert r1.getstate() == r2.getstate()
        assert r1.gauss() == r2.gauss()  # gauss_next written back


def test_connection_mutation_with_overridden_gauss_uses_it():
    class LoudGauss(random.Random):
        calls = 0

        def gauss(self, mu=0.0, sigma=1.0):
            LoudGauss.calls += 1
            return super().gauss(mu, sigma)

    cfg = Config.from_ini(XOR)
    g = evolved_genomes(PUBLISHED, generations=1, pop_size=4)[0]
    a, b = g.copy(), g.copy()
    _mutate_connections(a, MutationPlan.of(cfg.genome), LoudGauss(3))
    reference_mutate_connections(b, MutationPlan.of(cfg.genome), random.Random(3))
    assert LoudGauss.calls > 0
    assert list(a.connections.items()) == list(b.connections.items())


def test_mutate_plan_optional_and_node_rules_skip_only_inert_attributes():
    cfg = Config.from_ini(XOR).with_overrides({"DefaultGenome": {
        "activation_options": ["sigmoid", "tanh"], "activation_mutate_rate": 0.5}})
    plan = MutationPlan.of(cfg.genome)
    assert [name for name, _ in plan.node_rules] == ["bias", "activation"]
    for g in evolved_genomes(XOR, generations=3):
        a, b = g.copy(), g.copy()
        ra, rb = random.Random(g.key), random.Random(g.key)
        ta = InnovationTracker(global_counter=10_000, next_node_key=10_000)
        tb = InnovationTracker(global_counter=10_000, next_node_key=10_000)
        mutate(a, cfg.genome, ta, ra)
        mutate(b, cfg.genome, tb, rb, plan)
        assert (a.nodes, a.connections) == (b.nodes, b.connections)
        assert ra.getstate() == rb.getstate() and ta == tb


def reference_crossover(child: Genome, genome1: Genome, genome2: Genome, rng: random.Random,
                        disable_prob: float = 0.75) -> None:
    if genome1 is genome2:
        child.nodes = {k: n.copy() for k, n in genome1.nodes.items()}
        child.connections = {k: c.copy() for k, c in genome1.connections.items()}
        return
    p1, p2 = (genome1, genome2) if genome1.fitness > genome2.fitness else (genome2, genome1)
    by_innovation = {c.innovation: c for c in p2.connections.values()}
    for key, c1 in p1.connections.items():
        c2 = by_innovation.get(c1.innovation)
        if c2 is not None and c2.key == key:
            child.connections[key] = c1.crossover(c2, rng, disable_prob)
        else:
            child.connections[key] = c1.copy()
    for key, n1 in p1.nodes.items():
        n2 = p2.nodes.get(key)
        child.nodes[key] = n1.copy() if n2 is None else n1.crossover(n2, rng)


@pytest.mark.parametrize("disable_prob", [0.75, 0.0])
@pytest.mark.parametrize("path", [XOR, PUBLISHED])
def test_inlined_crossover_equals_gene_crossover(path, disable_prob):
    genomes = evolved_genomes(path)
    for i, a in enumerate(genomes):
        for b in (genomes[(3 * i + 1) % len(genomes)], a):
            fast, slow = Genome(0), Genome(0)
            r1, r2 = random.Random(i), random.Random(i)
            configure_crossover(fast, a, b, r1, disable_prob)
            reference_crossover(slow, a, b, r2, disable_prob)
            assert list(fast.connections.items()) == list(slow.connections.items())
            assert list(fast.nodes.items()) == list(slow.nodes.items())
            assert r1.getstate() == r2.getstate()
            for c in fast.connections.values():  # fresh gene objects, never the parents'
                assert all(c is not p.connections.get(c.key) for p in (a, b))


def reference_distance(a: Genome, b: Genome, c_dis: float, c_w: float) -> float:
    total = 0.0
    for mine, theirs in ((a.nodes, b.nodes), (a.connections, b.connections)):
        if not mine and not theirs:
            continue
        d, disjoint = 0.0, 0
        for k, g in mine.items():
            if k in theirs:
                d += g.distance(theirs[k], c_w)
            else:
                disjoint += 1
        disjoint += sum(1 for k in theirs if k not in mine)
        total += (d + c_dis * disjoint) / max(len(mine), len(theirs))
    return total


@pytest.mark.parametrize("path", [XOR, PUBLISHED])
def test_distance_equals_gene_distance_sum(path):
    genomes = evolved_genomes(path)
    cfg = Config.from_ini(path).genome
    c_dis, c_w = cfg.compatibility_disjoint_coefficient, cfg.compatibility_weight_coefficient
    for a in genomes[:12]:
        for b in genomes:
            d = a.distance(b, cfg)
            assert d == pytest.approx(reference_distance(a, b, c_dis, c_w), rel=1e-12, abs=1e-12)
    # the connection term factors c_w out of the sum; everything else is the gene distances
    empty = Genome(0)
    assert empty.distance(Genome(1), cfg) == 0.0
    a = Genome(2)
    a.nodes[0] = NodeGene(0, 0.5, 1.0, "sigmoid", "sum")
    a.connections[(-1, 0)] = ConnectionGene((-1, 0), 1.0, True, 1)
    assert a.distance(empty, cfg) == pytest.approx(2 * c_dis)


@pytest.mark.parametrize("enabled_before", [True, False])
def test_gc_pause_restores_collector_state(enabled_before):
    was = gc.isenabled()
    try:
        (gc.enable if enabled_before else gc.disable)()
        with _gc_paused():
            assert not gc.isenabled()
        assert gc.isenabled() == enabled_before
        with pytest.raises(RuntimeError), _gc_paused():
            raise RuntimeError
        assert gc.isenabled() == enabled_before
    finally:
        (gc.enable if was else gc.disable)()
