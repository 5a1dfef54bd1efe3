"""Genomes for the compile tests: a small mutation-heavy config, engine-made random genomes, an edge case."""

from __future__ import annotations

import random
from pathlib import Path

from prosky.neat import Config, ConnectionGene, Genome, NodeGene
from prosky.neat.compile import ACTIVATION_NAMES, AGGREGATION_NAMES
from prosky.neat.mutation import mutate
from prosky.neat.population import Population

PUBLISHED = Path(__file__).resolve().parents[1] / "prosky" / "data" / "prosky-published.ini"


def make_config(activations=ACTIVATION_NAMES, aggregations=AGGREGATION_NAMES, n_in=4, n_out=3) -> Config:
    """The published config, small, with the given options drawn at random and mutated often."""
    return Config.from_ini(PUBLISHED).replace(genome={
        "num_inputs": n_in, "num_outputs": n_out, "activation_options": tuple(activations),
        "activation_default": "random", "activation_mutate_rate": 0.5,
        "aggregation_options": tuple(aggregations), "aggregation_default": "random",
        "aggregation_mutate_rate": 0.5, "node_add_prob": 0.5, "conn_add_prob": 0.7,
        "node_delete_prob": 0.1, "conn_delete_prob": 0.3, "enabled_mutate_rate": 0.2,
        "response_mutate_rate": 0.5, "response_mutate_power": 0.5})


def random_genomes(config: Config, n: int, seed: int, max_mutations: int = 12) -> list[Genome]:
    """Real engine genomes, each mutated a random number of times (hidden, disabled, dangling genes)."""
    pop = Population(config.replace(neat={"pop_size": n}), seed=seed)
    rng = random.Random(seed)
    genomes = pop.ask()
    for g in genomes:
        for _ in range(rng.randrange(max_mutations + 1)):
            mutate(g, config.genome, pop.innovation, rng)
    return genomes


def edge_case_genome(act: str = "sigmoid", agg: str = "sum") -> Genome:
    """Output 0 without inputs, a bias neuron, disabled and dangling genes (4 inputs, 3 outputs)."""
    g = Genome(0)
    for k in (0, 1, 2, 10, 11, 12, 13, 14):
        g.nodes[k] = NodeGene(k, bias=0.1 * k - 0.4, response=1.0 + 0.1 * k, activation=act, aggregation=agg)
    conns = [((-1, 10), 0.7, True), ((11, 10), -1.3, True), ((10, 1), 0.9, True), ((-2, 1), 2.0, False),
             ((-3, 12), 1.1, True), ((12, 14), 0.5, True), ((-4, 13), 0.3, True), ((13, 2), 1.7, False),
             ((-4, 2), -0.6, True), ((-1, 2), 1.2, True), ((10, 2), 0.4, True)]
    for i, (key, w, on) in enumerate(conns):
        g.connections[key] = ConnectionGene(key, w, on, i + 1)
    return g
