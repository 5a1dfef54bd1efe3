"""Genes, genomes, crossover, distance and every mutation's invariants (property-style loops)."""

import random
from pathlib import Path

import pytest

from prosky.neat import Config, ConnectionGene, Genome, NodeGene
from prosky.neat.genome import configure_crossover, configure_new
from prosky.neat.innovation import InnovationTracker
from prosky.neat.mutation import (
    mutate,
    mutate_add_connection,
    mutate_add_node,
    mutate_delete_connection,
    mutate_delete_node,
)

XOR = Path(__file__).parent / "data" / "xor.ini"


def make_config(**genome) -> Config:
    return Config.from_ini(XOR).with_overrides({"DefaultGenome": genome})


def node(key, bias=0.0, response=1.0, act="sigmoid", agg="sum") -> NodeGene:
    return NodeGene(key, bias, response, act, agg)


def conn(i, o, w, enabled=True, innovation=0) -> ConnectionGene:
    return ConnectionGene((i, o), w, enabled, innovation)


def is_acyclic(genome: Genome) -> bool:
    succ: dict[int, list[int]] = {}
    for a, b in genome.connections:
        succ.setdefault(a, []).append(b)
    state: dict[int, int] = {}

    def visit(n: int) -> bool:
        if state.get(n) == 1:
            return False
        if state.get(n) == 2:
            return True
        state[n] = 1
        ok = all(visit(m) for m in succ.get(n, []))
        state[n] = 2
        return ok

    return all(visit(n) for n in list(succ))


def check_invariants(g: Genome, gc, feed_forward: bool = True) -> None:
    assert all(k in g.nodes for k in gc.output_keys), "an output node is missing"
    assert all(k >= 0 for k in g.nodes), "input pins must not have node genes"
    for (i, o), c in g.connections.items():
        assert c.key == (i, o)
        assert i in g.nodes or i in gc.input_keys, f"dangling source {i}"
        assert o in g.nodes, f"dangling target {o}"
        assert not (i in gc.output_keys and o in gc.output_keys and i != o)
    innovations = [c.innovation for c in g.connections.values()]
    assert len(innovations) == len(set(innovations)), "an innovation number is used twice"
    if feed_forward:
        assert is_acyclic(g), "feed-forward genome has a cycle"
    for c in g.connections.values():
        assert gc.weight_min_value <= c.weight <= gc.weight_max_value
    for n in g.nodes.values():
        assert gc.bias_min_value <= n.bias <= gc.bias_max_value
        assert n.activation in gc.activation_options and n.aggregation in gc.aggregation_options


def fresh(gc, key=1, seed=0, tracker=None):
    tracker = tracker or InnovationTracker(next_node_key=gc.num_outputs + gc.num_hidden)
    g = Genome(key)
    configure_new(g, gc, tracker, random.Random(seed))
    return g, tracker


# ---------------------------------------------------------------- distance


def test_distance_hand_computed():
    gc = make_config().genome  # c_disjoint = 1.0, c_weight = 0.5
    a, b = Genome(1), Genome(2)
    a.nodes = {0: node(0, bias=0.5), 3: node(3)}
    b.nodes = {0: node(0, bias=-0.5)}
    a.connections = {(-1, 0): conn(-1, 0, 1.0), (-2, 0): conn(-2, 0, -1.0), (-1, 3): conn(-1, 3, 0.5)}
    b.connections = {(-1, 0): conn(-1, 0, 0.0), (-2, 0): conn(-2, 0, -1.0, enabled=False)}
    # nodes: matching 0 -> |0.5 - -0.5| * 0.5 = 0.5; disjoint 3 -> 1.0; / max(2, 1) = 0.75
    # connections: |1 - 0| * 0.5 = 0.5; (0 + 1 enabled differs) * 0.5 = 0.5; disjoint 1; / 3 = 2/3
    expected = 0.75 + 2.0 / 3.0
    assert a.distance(b, gc) == pytest.approx(expected)
    assert b.distance(a, gc) == pytest.approx(expected)
    assert a.distance(a, gc) == 0.0


def test_distance_counts_activation_and_aggregation_and_empty_genomes():
    gc = make_config(compatibility_weight_coefficient=2.0, compatibility_disjoint_coefficient=3.0).genome
    a, b = Genome(1), Genome(2)
    a.nodes = {0: node(0, act="sigmoid", agg="sum")}
    b.nodes = {0: node(0, response=1.25, act="tanh", agg="max")}
    # (0.25 + 1 + 1) * 2 / 1 ; no connections on either side -> connection term 0
    assert a.distance(b, gc) == pytest.approx(4.5)
    b.connections = {(-1, 0): conn(-1, 0, 0.3)}
    assert a.distance(b, gc) == pytest.approx(4.5 + 3.0)


def test_distance_matches_neat_python():
    neat = pytest.importorskip("neat")
    cfg = make_config(node_add_prob=0.6, conn_add_prob=0.8, enabled_mutate_rate=0.3)
    theirs = neat.Config(neat.DefaultGenome, neat.DefaultReproduction, neat.DefaultSpeciesSet,
                         neat.DefaultStagnation, str(XOR)).genome_config
    theirs.compatibility_weight_coefficient = cfg.genome.compatibility_weight_coefficient
    rng = random.Random(5)
    tracker = InnovationTracker(next_node_key=1)
    genomes = []
    for k in range(12):
        g, _ = fresh(cfg.genome, key=k, seed=k, tracker=tracker)
        for _ in range(k):
            mutate(g, cfg.genome, tracker, rng)
        genomes.append(g)

    def to_neat(g):
        ng = neat.DefaultGenome(g.key)
        for k, n in g.nodes.items():
            x = neat.genes.DefaultNodeGene(k)
            x.bias, x.response, x.activation, x.aggregation, x.time_constant = (
                n.bias, n.response, n.activation, n.aggregation, n.time_constant)
            ng.nodes[k] = x
        for k, c in g.connections.items():
            x = neat.genes.DefaultConnectionGene(k, innovation=c.innovation)
            x.weight, x.enabled = c.weight, c.enabled
            ng.connections[k] = x
        return ng

    for a in genomes:
        for b in genomes:
            expected = to_neat(a).distance(to_neat(b), theirs)
            assert a.distance(b, cfg.genome) == pytest.approx(expected, abs=1e-12)


# ---------------------------------------------------------------- creation


def test_initial_topologies():
    gc = make_config(num_hidden=2, initial_connection="full_nodirect").genome
    g, tracker = fresh(gc)
    assert list(g.nodes) == [0, 1, 2]  # output 0, hidden 1 and 2
    assert sorted(g.connections) == sorted([(-1, 1), (-1, 2), (-2, 1), (-2, 2), (1, 0), (2, 0)])
    assert tracker.next_node_key == 3
    g2, _ = fresh(gc, key=2, seed=9, tracker=tracker)
    assert {k: c.innovation for k, c in g.connections.items()} == \
        {k: c.innovation for k, c in g2.connections.items()}  # same generation, same numbers
    direct = fresh(make_config(num_hidden=2, initial_connection="full_direct").genome)[0]
    assert (-1, 0) in direct.connections and len(direct.connections) == 8
    assert fresh(make_config(initial_connection="unconnected").genome)[0].connections == {}
    fs = fresh(make_config(initial_connection="fs_neat").genome)[0]
    assert len(fs.connections) == 1
    partial = fresh(make_config(num_inputs=10, initial_connection="partial_direct 0.5").genome)[0]
    assert len(partial.connections) == 5
    rec = fresh(make_config(feed_forward=False, initial_connection="full").genome)[0]
    assert (0, 0) in rec.connections


# ---------------------------------------------------------------- crossover


def test_crossover_of_two_copies_is_a_copy():
    cfg = make_config(node_add_prob=0.5, conn_add_prob=0.9, enabled_mutate_rate=0.2)
    gc = cfg.genome
    for seed in range(60):
        rng = random.Random(seed)
        g, tracker = fresh(gc, seed=seed)
        for _ in range(10):
            mutate(g, gc, tracker, rng)
        g.fitness = 1.0
        twin = g.copy(key=99)
        child = Genome(100)
        configure_crossover(child, g, twin, rng)
        assert child.nodes == g.nodes and child.connections == g.connections
        assert list(child.connections) == list(g.connections)


def test_crossover_aligns_by_innovation_and_takes_extras_from_fitter():
    fit, weak = Genome(1), Genome(2)
    fit.nodes = {0: node(0, bias=1.0), 5: node(5, bias=5.0)}
    weak.nodes = {0: node(0, bias=-1.0), 6: node(6)}
    fit.connections = {(-1, 0): conn(-1, 0, 1.0, innovation=1), (-1, 5): conn(-1, 5, 2.0, innovation=7),
                       (-2, 0): conn(-2, 0, 3.0, innovation=2)}
    weak.connections = {(-1, 0): conn(-1, 0, -1.0, innovation=1), (-1, 6): conn(-1, 6, 9.0, innovation=8),
                        (-2, 0): conn(-2, 0, -3.0, innovation=4)}  # same key, other innovation
    fit.fitness, weak.fitness = 2.0, 1.0
    seen_w, seen_b = set(), set()
    for seed in range(400):
        child = Genome(3)
        parents = (fit, weak) if seed % 2 else (weak, fit)
        configure_crossover(child, *parents, random.Random(seed))
        assert list(child.connections) == list(fit.connections)
        assert list(child.nodes) == list(fit.nodes)
        assert child.connections[(-1, 5)].weight == 2.0  # disjoint from the fitter parent
        assert child.connections[(-2, 0)].weight == 3.0  # key matches but innovation differs
        assert child.nodes[5].bias == 5.0
        seen_w.add(child.connections[(-1, 0)].weight)
        seen_b.add(child.nodes[0].bias)
    assert seen_w == {1.0, -1.0} and seen_b == {1.0, -1.0}


@pytest.mark.parametrize("disable_prob", [0.75, 0.0, 0.3])
def test_crossover_attribute_choice_is_fifty_fifty_and_disable_rule(disable_prob):
    """neat-python 2.0's rule (0.75, the default), 0.92's (0.0: `enabled` is drawn like any attribute)
    and one in between."""
    a, b = Genome(1), Genome(2)
    a.nodes, b.nodes = {0: node(0)}, {0: node(0)}
    a.connections = {(-1, 0): conn(-1, 0, 1.0, innovation=1)}
    b.connections = {(-1, 0): conn(-1, 0, 2.0, enabled=False, innovation=1)}
    a.fitness = b.fitness = 0.0
    rng = random.Random(0)
    n, from_a, disabled = 4000, 0, 0
    for _ in range(n):
        child = Genome(3)
        configure_crossover(child, a, b, rng, disable_prob)
        c = child.connections[(-1, 0)]
        from_a += c.weight == 1.0
        disabled += not c.enabled
    assert abs(from_a / n - 0.5) < 0.04
    # P(disabled) = P(inherit False) + P(inherit True) * disable_prob
    assert abs(disabled / n - (0.5 + 0.5 * disable_prob)) < 0.03


def test_crossover_of_two_enabled_genes_stays_enabled_whatever_the_disable_prob():
    a, b = Genome(1), Genome(2)
    a.nodes, b.nodes = {0: node(0)}, {0: node(0)}
    a.connections = {(-1, 0): conn(-1, 0, 1.0, innovation=1)}
    b.connections = {(-1, 0): conn(-1, 0, 2.0, innovation=1)}
    a.fitness = b.fitness = 0.0
    rng = random.Random(0)
    for _ in range(200):
        child = Genome(3)
        configure_crossover(child, a, b, rng, 1.0)
        assert child.connections[(-1, 0)].enabled


# ---------------------------------------------------------------- mutations


@pytest.mark.parametrize("single", [False, True])
def test_mutation_invariants_over_many_seeds(single):
    cfg = make_config(node_add_prob=0.4, node_delete_prob=0.2, conn_add_prob=0.7, conn_delete_prob=0.2,
                      enabled_mutate_rate=0.2, weight_mutate_power=3.0, bias_mutate_power=5.0,
                      weight_max_value=2.0, weight_min_value=-2.0, bias_max_value=1.0, bias_min_value=-1.0,
                      activation_options=["sigmoid", "tanh", "relu"], activation_mutate_rate=0.3,
                      single_structural_mutation=single, num_outputs=3)
    gc = cfg.genome
    for seed in range(150):
        rng = random.Random(seed)
        g, tracker = fresh(gc, seed=seed)
        for step in range(25):
            if step % 5 == 0:
                tracker.reset_generation()
            before_nodes, before_conns = set(g.nodes), set(g.connections)
            mutate(g, gc, tracker, rng)
            check_invariants(g, gc)
            if single:
                dn = len(set(g.nodes) ^ before_nodes)
                dc = len(set(g.connections) ^ before_conns)
                # one structural change: add node (+1 node, +2 conns), delete node (-1 node, -k conns),
                # add / delete connection (+-1 conn), or nothing
                assert dn <= 1 and (dn == 1 or dc <= 1), (dn, dc)


def test_recurrent_mutation_keeps_outputs_and_may_cycle():
    cfg = make_config(feed_forward=False, node_add_prob=0.5, conn_add_prob=0.9, num_outputs=2)
    gc = cfg.genome
    any_cycle = False
    for seed in range(40):
        rng = random.Random(seed)
        g, tracker = fresh(gc, seed=seed)
        for _ in range(30):
            mutate(g, gc, tracker, rng)
            check_invariants(g, gc, feed_forward=False)
        any_cycle |= not is_acyclic(g)
    assert any_cycle


def test_add_node_splits_a_connection():
    gc = make_config().genome
    for seed in range(50):
        rng = random.Random(seed)
        g, tracker = fresh(gc, seed=seed)
        old = {k: c.copy() for k, c in g.connections.items()}
        new_key = mutate_add_node(g, gc, tracker, rng)
        assert new_key is not None and new_key >= gc.num_outputs and g.nodes[new_key].bias == 0.0
        split = [k for k in old if not g.connections[k].enabled and old[k].enabled]
        assert len(split) == 1
        i, o = split[0]
        assert g.connections[(i, new_key)].weight == 1.0 and g.connections[(i, new_key)].enabled
        assert g.connections[(new_key, o)].weight == old[(i, o)].weight
        assert g.connections[(new_key, o)].enabled
        assert len(g.connections) == len(old) + 2


def test_same_split_in_one_generation_is_the_same_innovation():
    gc = make_config().genome
    tracker = InnovationTracker(next_node_key=1)
    a, _ = fresh(gc, key=1, tracker=tracker)
    b, _ = fresh(gc, key=2, seed=1, tracker=tracker)
    a.connections = {(-1, 0): a.connections[(-1, 0)]}
    b.connections = {(-1, 0): b.connections[(-1, 0)]}
    ka = mutate_add_node(a, gc, tracker, random.Random(0))
    kb = mutate_add_node(b, gc, tracker, random.Random(1))
    assert ka == kb
    assert a.connections[(-1, ka)].innovation == b.connections[(-1, kb)].innovation
    assert a.connections[(ka, 0)].innovation == b.connections[(kb, 0)].innovation
    tracker.reset_generation()
    c, _ = fresh(gc, key=3, tracker=tracker)
    c.connections = {(-1, 0): c.connections[(-1, 0)]}
    kc = mutate_add_node(c, gc, tracker, random.Random(2))
    assert kc != ka and c.connections[(-1, kc)].innovation > a.connections[(ka, 0)].innovation


def test_same_new_connection_in_one_generation_gets_the_same_number():
    gc = make_config(initial_connection="unconnected").genome
    tracker = InnovationTracker(next_node_key=1)
    numbers = {}
    for seed in range(30):
        g, _ = fresh(gc, key=seed, tracker=tracker)
        key = mutate_add_connection(g, gc, tracker, random.Random(seed))
        if key is not None:
            numbers.setdefault(key, set()).add(g.connections[key].innovation)
    assert len(numbers) == 2 and all(len(v) == 1 for v in numbers.values())
    assert len({next(iter(v)) for v in numbers.values()}) == 2


def test_add_connection_rejects_cycles_and_surer_reenables():
    gc = make_config().genome
    g = Genome(1)
    g.nodes = {0: node(0), 1: node(1)}
    g.connections = {(-1, 1): conn(-1, 1, 1.0, innovation=1), (1, 0): conn(1, 0, 1.0, innovation=2)}
    tracker = InnovationTracker(next_node_key=2)
    for seed in range(200):
        mutate_add_connection(g, gc, tracker, random.Random(seed))
        assert (0, 1) not in g.connections and (1, 1) not in g.connections
        assert is_acyclic(g)
    surer = make_config(structural_mutation_surer="true", num_inputs=1).genome
    h = Genome(2)
    h.nodes = {0: node(0)}
    h.connections = {(-1, 0): conn(-1, 0, 0.5, enabled=False, innovation=1)}
    mutate_add_connection(h, surer, tracker, random.Random(0))
    assert h.connections[(-1, 0)].enabled
    h.connections[(-1, 0)].enabled = False
    mutate_add_connection(h, make_config(num_inputs=1).genome, tracker, random.Random(0))
    assert not h.connections[(-1, 0)].enabled  # not surer: nothing happens


def test_delete_node_and_connection():
    gc = make_config().genome
    for seed in range(50):
        rng = random.Random(seed)
        g, tracker = fresh(gc, seed=seed)
        for _ in range(3):
            mutate_add_node(g, gc, tracker, rng)
        hidden = [k for k in g.nodes if k not in gc.output_keys]
        key = mutate_delete_node(g, gc, rng)
        assert key in hidden and key not in g.nodes
        assert all(key not in ck for ck in g.connections)
        check_invariants(g, gc)
        n = len(g.connections)
        mutate_delete_connection(g, rng)
        assert len(g.connections) == n - 1
    only_outputs = Genome(1)
    only_outputs.nodes = {0: node(0)}
    assert mutate_delete_node(only_outputs, gc, random.Random(0)) is None
    assert 0 in only_outputs.nodes
    assert mutate_delete_connection(only_outputs, random.Random(0)) is None


def test_float_attributes_perturbed_replaced_and_clamped():
    gc = make_config(weight_mutate_rate=1.0, weight_replace_rate=0.0, weight_mutate_power=100.0,
                     weight_max_value=1.5, weight_min_value=-0.5, conn_add_prob=0.0, conn_delete_prob=0.0,
                     node_add_prob=0.0, node_delete_prob=0.0).genome
    g, tracker = fresh(gc)
    rng = random.Random(0)
    seen = set()
    for _ in range(50):
        mutate(g, gc, tracker, rng)
        seen.update(c.weight for c in g.connections.values())
    assert min(seen) == -0.5 and max(seen) == 1.5 and len(seen) > 2
    rep = make_config(weight_mutate_rate=0.0, weight_replace_rate=1.0, weight_init_mean=0.25,
                      weight_init_stdev=0.0, conn_add_prob=0.0, conn_delete_prob=0.0,
                      node_add_prob=0.0, node_delete_prob=0.0).genome
    g, tracker = fresh(gc)
    mutate(g, rep, tracker, rng)
    assert all(c.weight == 0.25 for c in g.connections.values())
    keep = make_config(weight_mutate_rate=0.0, weight_replace_rate=0.0, conn_add_prob=0.0,
                       conn_delete_prob=0.0, node_add_prob=0.0, node_delete_prob=0.0,
                       enabled_mutate_rate=0.0, bias_mutate_rate=0.0, bias_replace_rate=0.0).genome
    g, tracker = fresh(gc)
    before = g.copy()
    mutate(g, keep, tracker, rng)
    assert g.connections == before.connections and g.nodes == before.nodes


def test_activation_aggregation_changes_and_enable_toggling():
    gc = make_config(activation_options=["sigmoid", "tanh", "relu"], activation_mutate_rate=1.0,
                     aggregation_options=["sum", "max"], aggregation_mutate_rate=1.0,
                     enabled_mutate_rate=1.0, num_outputs=4, conn_add_prob=0.0, conn_delete_prob=0.0,
                     node_add_prob=0.0, node_delete_prob=0.0).genome
    g, tracker = fresh(gc)
    rng = random.Random(0)
    acts, aggs, flags = set(), set(), []
    for _ in range(30):
        mutate(g, gc, tracker, rng)
        acts.update(n.activation for n in g.nodes.values())
        aggs.update(n.aggregation for n in g.nodes.values())
        flags += [c.enabled for c in g.connections.values()]
    assert acts == {"sigmoid", "tanh", "relu"} and aggs == {"sum", "max"}
    assert 0.4 < sum(flags) / len(flags) < 0.6  # a fair coin per redraw
