"""Mutation of one genome, with neat-python 2.0.0's config keys, order and meanings.

Structural mutations come first (each with its own probability, or exactly one of them when
``single_structural_mutation``), then every connection gene's weight/enabled, then every node
gene's bias/response/activation/aggregation/time_constant. Output nodes are never deleted and,
with ``feed_forward``, no connection that would close a cycle (disabled ones included) is added.

Deliberate differences: candidates are drawn from key-ordered lists (neat-python draws from
sets), and splitting a connection reuses this generation's node key for that split (see
``innovation``). As in neat-python, add-node may split a disabled connection.
"""

from __future__ import annotations

import random

from prosky.neat.genes import BoolAttr, ConnectionGene, FloatAttr
from prosky.neat.genome import Genome, new_connection, new_node
from prosky.neat.graphs import creates_cycle
from prosky.neat.innovation import InnovationTracker
from prosky.neat.sections import GenomeConfig


def mutate(genome: Genome, config: GenomeConfig, tracker: InnovationTracker,
           rng: random.Random) -> None:
    """Apply neat-python's full mutation step to ``genome`` in place."""
    if config.single_structural_mutation:
        div = max(1.0, config.node_add_prob + config.node_delete_prob
                  + config.conn_add_prob + config.conn_delete_prob)
        r = rng.random()
        edge = config.node_add_prob / div
        if r < edge:
            mutate_add_node(genome, config, tracker, rng)
        elif r < (edge := edge + config.node_delete_prob / div):
            mutate_delete_node(genome, config, rng)
        elif r < (edge := edge + config.conn_add_prob / div):
            mutate_add_connection(genome, config, tracker, rng)
        elif r < edge + config.conn_delete_prob / div:
            mutate_delete_connection(genome, rng)
    else:
        if rng.random() < config.node_add_prob:
            mutate_add_node(genome, config, tracker, rng)
        if rng.random() < config.node_delete_prob:
            mutate_delete_node(genome, config, rng)
        if rng.random() < config.conn_add_prob:
            mutate_add_connection(genome, config, tracker, rng)
        if rng.random() < config.conn_delete_prob:
            mutate_delete_connection(genome, rng)
    a = config.attrs
    _mutate_connections(genome, a["weight"], a["enabled"], rng)
    bias, response = a["bias"], a["response"]
    activation, aggregation, tc = a["activation"], a["aggregation"], a["time_constant"]
    for ng in genome.nodes.values():
        ng.bias = bias.mutate(ng.bias, rng)
        ng.response = response.mutate(ng.response, rng)
        ng.activation = activation.mutate(ng.activation, rng)
        ng.aggregation = aggregation.mutate(ng.aggregation, rng)
        ng.time_constant = tc.mutate(ng.time_constant, rng)


def _mutate_connections(genome: Genome, weight: FloatAttr, enabled: BoolAttr, rng: random.Random) -> None:
    """``weight.mutate`` then ``enabled.mutate`` on every connection, inlined (the hot loop)."""
    rand, gauss = rng.random, rng.gauss
    mutate_rate, power = weight.mutate_rate, weight.mutate_power
    replace_edge = weight.replace_rate + weight.mutate_rate
    lo, hi = weight.min_value, weight.max_value
    touch_weight = weight.mutate_rate > 0.0 or weight.replace_rate > 0.0
    to_false = enabled.mutate_rate + enabled.rate_to_false_add
    to_true = enabled.mutate_rate + enabled.rate_to_true_add
    for cg in genome.connections.values():
        if touch_weight:
            r = rand()
            if r < mutate_rate:
                v = cg.weight + gauss(0.0, power)
                cg.weight = hi if v > hi else (lo if v < lo else v)
            elif r < replace_edge:
                cg.weight = weight.init(rng)
        rate = to_false if cg.enabled else to_true
        if rate > 0 and rand() < rate:
            cg.enabled = rand() < 0.5

def mutate_add_node(genome: Genome, config: GenomeConfig, tracker: InnovationTracker,
                    rng: random.Random) -> int | None:
    """Split a random connection i->o: disable it, add i->new (weight 1.0) and new->o (old weight).

    The new node starts with bias 0.0. Without connections, add a connection instead when
    ``structural_mutation_surer`` says so. Returns the new node key, or None.
    """
    if not genome.connections:
        if config.surer:
            mutate_add_connection(genome, config, tracker, rng)
        return None
    split = rng.choice(list(genome.connections.values()))
    i, o = split.key
    key = tracker.split_node_key(split.key, genome.nodes)
    node = new_node(config, key, rng)
    node.bias = 0.0
    genome.nodes[key] = node
    split.enabled = False
    genome.connections[(i, key)] = ConnectionGene(
        (i, key), 1.0, True, tracker.get_innovation_number(i, key, "add_node_in"))
    genome.connections[(key, o)] = ConnectionGene(
        (key, o), split.weight, True, tracker.get_innovation_number(key, o, "add_node_out"))
    return key


def mutate_add_connection(genome: Genome, config: GenomeConfig, tracker: InnovationTracker,
                          rng: random.Random) -> tuple[int, int] | None:
    """Try one random new connection; returns its key, or None when the draw was rejected.

    The target is any output/hidden node; the source any input or hidden node. An existing
    connection is re-enabled instead when ``structural_mutation_surer``; output->output links and,
    for feed-forward genomes, cycle-closing links are rejected.
    """
    out_node = rng.choice(list(genome.nodes))
    outputs = config.output_key_tuple
    sources = list(config.input_key_tuple) + [k for k in genome.nodes if k not in outputs]
    in_node = rng.choice(sources)
    key = (in_node, out_node)
    existing = genome.connections.get(key)
    if existing is not None:
        if config.surer:
            existing.enabled = True
        return None
    if in_node in outputs and out_node in outputs:
        return None
    if config.feed_forward and creates_cycle(genome.connections, key):
        return None
    number = tracker.get_innovation_number(in_node, out_node, "add_connection")
    genome.connections[key] = new_connection(config, key, number, rng)
    return key


def mutate_delete_node(genome: Genome, config: GenomeConfig, rng: random.Random) -> int | None:
    """Delete a random hidden node and every connection touching it; returns its key or None."""
    outputs = config.output_key_tuple
    available = [k for k in genome.nodes if k not in outputs]
    if not available:
        return None
    key = rng.choice(available)
    for ck in [ck for ck in genome.connections if key in ck]:
        del genome.connections[ck]
    del genome.nodes[key]
    return key


def mutate_delete_connection(genome: Genome, rng: random.Random) -> tuple[int, int] | None:
    """Delete a random connection (enabled or not); returns its key or None."""
    if not genome.connections:
        return None
    key = rng.choice(list(genome.connections))
    del genome.connections[key]
    return key
