"""Genomes: creation from the config, crossover aligned by innovation number, genetic distance.

Conventions are neat-python's: input pins are keyed -1..-n and have no genes, output nodes are
0..m-1, hidden nodes take keys from the innovation tracker; ``nodes`` holds output and hidden
node genes only and ``connections`` is keyed by (in, out).

Deliberate differences from neat-python 2.0.0: initial hidden nodes (``num_hidden``) get the same
keys m..m+h-1 in every initial genome (neat-python numbers them apart, so they never match);
candidate lists are built in key order rather than from sets, so runs are bit-reproducible.
"""

from __future__ import annotations

import random

from prosky.neat.genes import ConnectionGene, NodeGene
from prosky.neat.innovation import InnovationTracker
from prosky.neat.sections import GenomeConfig


class Genome:
    """One individual: node genes, connection genes, and its fitness once evaluated."""

    __slots__ = ("key", "nodes", "connections", "fitness")

    def __init__(self, key: int) -> None:
        self.key: int = key
        self.nodes: dict[int, NodeGene] = {}
        self.connections: dict[tuple[int, int], ConnectionGene] = {}
        self.fitness: float | None = None

    def __repr__(self) -> str:
        n, c = self.size()
        return f"Genome(key={self.key}, fitness={self.fitness}, nodes={n}, enabled_connections={c})"

    def copy(self, key: int | None = None) -> Genome:
        """An independent copy (with a new key if given); fitness is copied too."""
        g = Genome(self.key if key is None else key)
        g.nodes = {k: n.copy() for k, n in self.nodes.items()}
        g.connections = {k: c.copy() for k, c in self.connections.items()}
        g.fitness = self.fitness
        return g

    def size(self) -> tuple[int, int]:
        """(number of nodes, number of enabled connections), as neat-python."""
        return len(self.nodes), sum(1 for c in self.connections.values() if c.enabled)

    def distance(self, other: Genome, config: GenomeConfig) -> float:
        """neat-python 2.x distance: node term + connection term, each divided by the larger count."""
        c_dis = config.compatibility_disjoint_coefficient
        c_w = config.compatibility_weight_coefficient
        nodes1, nodes2 = self.nodes, other.nodes
        node_distance = 0.0
        if nodes1 or nodes2:
            missing = 0  # genes of self that other lacks
            get2 = nodes2.get
            for k, n1 in nodes1.items():
                n2 = get2(k)
                if n2 is None:
                    missing += 1
                else:  # inlined NodeGene.distance (hot loop)
                    d = abs(n1.bias - n2.bias) + abs(n1.response - n2.response)
                    d += abs(n1.time_constant - n2.time_constant)
                    if n1.activation != n2.activation:
                        d += 1.0
                    if n1.aggregation != n2.aggregation:
                        d += 1.0
                    node_distance += d * c_w
            size1, size2 = len(nodes1), len(nodes2)
            disjoint = missing + size2 - (size1 - missing)
            node_distance = (node_distance + c_dis * disjoint) / max(size1, size2)
        conn_distance = 0.0
        conns1, conns2 = self.connections, other.connections
        if conns1 or conns2:
            # sum of (|dw| + [enabled differs]) * c_w over matching genes, with c_w factored out
            missing, flips, wsum = 0, 0, 0.0
            get2 = conns2.get
            for k, c1 in conns1.items():
                c2 = get2(k)
                if c2 is None:
                    missing += 1
                else:
                    wsum += abs(c1.weight - c2.weight)
                    if c1.enabled != c2.enabled:
                        flips += 1
            size1, size2 = len(conns1), len(conns2)
            disjoint = missing + size2 - (size1 - missing)
            conn_distance = ((wsum + flips) * c_w + c_dis * disjoint) / max(size1, size2)
        return node_distance + conn_distance


def new_node(config: GenomeConfig, key: int, rng: random.Random) -> NodeGene:
    """A node gene with freshly initialised attributes."""
    a = config.attrs
    return NodeGene(key, a["bias"].init(rng), a["response"].init(rng), a["activation"].init(rng),
                    a["aggregation"].init(rng), a["time_constant"].init(rng))


def new_connection(config: GenomeConfig, key: tuple[int, int], innovation: int,
                   rng: random.Random) -> ConnectionGene:
    """A connection gene with freshly initialised weight and enabled flag."""
    a = config.attrs
    return ConnectionGene(key, a["weight"].init(rng), a["enabled"].init(rng), innovation)


def _initial_connections(genome: Genome, config: GenomeConfig, direct: bool) -> list[tuple[int, int]]:
    """neat-python's ``compute_full_connections``."""
    outputs = list(config.output_key_tuple)
    hidden = [k for k in genome.nodes if k not in config.output_key_tuple]
    pairs: list[tuple[int, int]] = []
    if hidden:
        pairs += [(i, h) for i in config.input_key_tuple for h in hidden]
        pairs += [(h, o) for h in hidden for o in outputs]
    if direct or not hidden:
        pairs += [(i, o) for i in config.input_key_tuple for o in outputs]
    if not config.feed_forward:
        pairs += [(n, n) for n in genome.nodes]
    return pairs


def configure_new(genome: Genome, config: GenomeConfig, tracker: InnovationTracker,
                  rng: random.Random) -> None:
    """Fill an empty genome: output nodes, ``num_hidden`` hidden nodes, initial connectivity."""
    for k in config.output_key_tuple:
        genome.nodes[k] = new_node(config, k, rng)
    for i in range(config.num_hidden):
        k = config.num_outputs + i
        genome.nodes[k] = new_node(config, k, rng)
    kind = config.connection_type
    if kind.startswith("fs_neat"):
        source = rng.choice(config.input_key_tuple)
        if kind == "fs_neat_hidden":
            targets = list(genome.nodes)
        else:
            targets = list(config.output_key_tuple)
        pairs = [(source, t) for t in targets]
    elif kind.startswith("full"):
        pairs = _initial_connections(genome, config, direct=kind == "full_direct")
    elif kind.startswith("partial"):
        pairs = _initial_connections(genome, config, direct=kind == "partial_direct")
        rng.shuffle(pairs)
        pairs = pairs[: int(round(len(pairs) * config.connection_fraction))]
    else:
        pairs = []
    for key in pairs:
        number = tracker.get_innovation_number(key[0], key[1], "initial_connection")
        genome.connections[key] = new_connection(config, key, number, rng)


def configure_crossover(child: Genome, genome1: Genome, genome2: Genome, rng: random.Random,
                        disable_prob: float = 0.75) -> None:
    """Fill ``child`` from two evaluated parents, aligning connection genes by innovation number.

    Matching genes (same innovation and key) mix attributes 50/50, and one disabled in either parent
    is then disabled with p = ``disable_prob`` (the config's ``enabled_crossover_disable_prob``);
    disjoint and excess genes, and node genes missing from the other parent, come from the fitter
    parent only (genome2 on a tie, as neat-python). The same genome as both parents gives a copy
    without drawing random numbers (neat-python draws, to the same effect). The child's connections
    are a subset of an acyclic parent's, so it stays acyclic without neat-python's per-gene cycle
    check.
    """
    if genome1 is genome2:  # same parent twice: the child is an exact copy, no draws needed
        child.nodes = {k: n.copy() for k, n in genome1.nodes.items()}
        child.connections = {k: ConnectionGene(k, c.weight, c.enabled, c.innovation)
                             for k, c in genome1.connections.items()}
        return
    if genome1.fitness > genome2.fitness:  # type: ignore[operator]
        p1, p2 = genome1, genome2
    else:
        p1, p2 = genome2, genome1
    by_innovation = {c.innovation: c for c in p2.connections.values()}
    # a copy of p1's dict has the child's keys, in the child's order, at the child's size;
    # the loop below replaces every value (cheaper than growing a new dict key by key)
    conns = child.connections = dict(p1.connections)
    rand = rng.random
    for key, c1 in p1.connections.items():
        c2 = by_innovation.get(c1.innovation)
        if c2 is not None and c2.key == key:  # inlined ConnectionGene.crossover (hot loop)
            weight = c1.weight if rand() > 0.5 else c2.weight
            if c1.enabled and c2.enabled:
                rand()  # the enabled coin: either parent gives True
                conns[key] = ConnectionGene(key, weight, True, c1.innovation)
            else:
                enabled = c1.enabled if rand() > 0.5 else c2.enabled
                if rand() < disable_prob:
                    enabled = False
                conns[key] = ConnectionGene(key, weight, enabled, c1.innovation)
        else:
            conns[key] = ConnectionGene(key, c1.weight, c1.enabled, c1.innovation)
    nodes2 = p2.nodes
    for key, n1 in p1.nodes.items():
        n2 = nodes2.get(key)
        child.nodes[key] = n1.copy() if n2 is None else n1.crossover(n2, rng)
