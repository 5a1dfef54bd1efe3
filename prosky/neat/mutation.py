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
from dataclasses import dataclass
from math import cos, log, sin, sqrt
from math import tau as TWOPI

from prosky.neat.genes import BoolAttr, ConnectionGene, FloatAttr, StringAttr
from prosky.neat.genome import Genome, new_connection, new_node
from prosky.neat.graphs import creates_cycle
from prosky.neat.innovation import InnovationTracker
from prosky.neat.sections import GenomeConfig

NODE_ATTRS = ("bias", "response", "activation", "aggregation", "time_constant")
"""Node gene attributes in the order their mutations draw random numbers."""


@dataclass(frozen=True, slots=True)
class MutationPlan:
    """The config's attribute rules as the per-gene loops use them; build once, reuse per genome."""

    weight: FloatAttr
    enabled: BoolAttr
    weight_can_change: bool
    weight_gaussian_init: bool
    enabled_rate_when_true: float
    """Probability of redrawing an enabled connection's flag (mutate_rate + rate_to_false_add)."""
    enabled_rate_when_false: float
    """Probability of redrawing a disabled connection's flag (mutate_rate + rate_to_true_add)."""
    node_rules: tuple[tuple[str, FloatAttr | StringAttr], ...]
    """(attribute, rule) in NODE_ATTRS order, leaving out rules that never draw nor change."""

    @classmethod
    def of(cls, config: GenomeConfig) -> MutationPlan:
        """The plan for ``config``."""
        a = config.attrs
        weight, enabled = a["weight"], a["enabled"]
        return cls(weight, enabled, weight.can_change, weight.gaussian_init,
                   enabled.mutate_rate + enabled.rate_to_false_add,
                   enabled.mutate_rate + enabled.rate_to_true_add,
                   tuple((name, a[name]) for name in NODE_ATTRS if a[name].can_change))


def mutate(genome: Genome, config: GenomeConfig, tracker: InnovationTracker,
           rng: random.Random, plan: MutationPlan | None = None) -> None:
    """Apply neat-python's full mutation step to ``genome`` in place.

    ``plan`` is ``MutationPlan.of(config)``, built here if not given (pass it when mutating many
    genomes with one config).
    """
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
    if plan is None:
        plan = MutationPlan.of(config)
    _mutate_connections(genome, plan, rng)
    rules = plan.node_rules  # a rule left out of the plan would neither draw nor change anything
    for ng in genome.nodes.values():
        for name, rule in rules:
            setattr(ng, name, rule.mutate(getattr(ng, name), rng))


def _mutate_connections(genome: Genome, plan: MutationPlan, rng: random.Random) -> None:
    """``weight.mutate`` then ``enabled.mutate`` on every connection, inlined (the hot loop).

    ``rng.gauss`` is inlined too: the lines marked "gauss" are CPython's ``random.Random.gauss``
    (Box-Muller, whose second value waits in ``rng.gauss_next``), kept bit for bit, with the
    spare value held in a local and written back at the end (the loop's one other use of ``rng``,
    a uniform ``weight.init``, leaves ``gauss_next`` alone). A subclass that overrides ``gauss``
    gets the plain per-gene rule calls instead. tests/test_neat_fastpaths.py checks both.
    """
    weight, enabled = plan.weight, plan.enabled
    if type(rng).gauss is not random.Random.gauss:
        for cg in genome.connections.values():
            cg.weight = weight.mutate(cg.weight, rng)
            cg.enabled = enabled.mutate(cg.enabled, rng)
        return
    rand = rng.random
    mutate_rate, power = weight.mutate_rate, weight.mutate_power
    replace_edge = weight.replace_rate + weight.mutate_rate
    lo, hi = weight.min_value, weight.max_value
    touch_weight, gaussian_init = plan.weight_can_change, plan.weight_gaussian_init
    init_mean, init_stdev = weight.init_mean, weight.init_stdev
    to_false, to_true = plan.enabled_rate_when_true, plan.enabled_rate_when_false
    spare = rng.gauss_next  # gauss
    for cg in genome.connections.values():
        if touch_weight:
            r = rand()
            if r < mutate_rate or (r < replace_edge and gaussian_init):  # one gauss either way
                if spare is None:  # gauss
                    x2pi = rand() * TWOPI  # gauss
                    g2rad = sqrt(-2.0 * log(1.0 - rand()))  # gauss
                    z = cos(x2pi) * g2rad  # gauss
                    spare = sin(x2pi) * g2rad  # gauss
                else:  # gauss
                    z, spare = spare, None  # gauss
                if r < mutate_rate:  # perturb: weight + gauss(0, power), gauss = mu + z * sigma
                    v = cg.weight + (0.0 + z * power)
                else:  # replace: init = clamp(gauss(init_mean, init_stdev))
                    v = init_mean + z * init_stdev
                cg.weight = hi if v > hi else (lo if v < lo else v)
            elif r < replace_edge:
                cg.weight = weight.init(rng)  # uniform init: draws no gauss, spare stays valid
        rate = to_false if cg.enabled else to_true
        if rate > 0 and rand() < rate:
            cg.enabled = rand() < 0.5
    rng.gauss_next = spare  # gauss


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
