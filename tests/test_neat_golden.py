"""Golden runs: seeded 30-generation runs must reproduce recorded digests bit for bit.

Each digest is the sha256 of a canonical dump, after every generation, of every genome (key,
fitness, node and connection genes in dict order, floats as ``float.hex``), every species
(members in order, representative, fitness history, last_improved), the innovation tracker and
the RNG state. The fitness is a deterministic function of the genome, so any change to the RNG
call sequence or to reproduction/mutation/speciation semantics changes the digest.

The digests were recorded with the engine before its performance work; they may only change
with a deliberate, documented change of semantics (then record them again and say why).
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import pytest

from prosky.neat import Config, Genome, Population

DATA = Path(__file__).parent / "data"
PUBLISHED = Path(__file__).resolve().parents[1] / "prosky" / "data" / "prosky-published.ini"
XOR = DATA / "xor.ini"
GENERATIONS = 30

BRANCHY = {
    # xor.ini with the rarer branches switched on: hidden nodes, partial connectivity, uniform
    # init, single structural mutation (so surer by default), activation/response/enabled
    # mutation with direction-dependent rates.
    "DefaultGenome": {
        "num_hidden": 2,
        "initial_connection": "partial_direct 0.6",
        "single_structural_mutation": True,
        "activation_options": ["sigmoid", "tanh", "relu"],
        "activation_default": "random",
        "activation_mutate_rate": 0.2,
        "aggregation_options": ["sum", "product"],
        "aggregation_mutate_rate": 0.1,
        "response_mutate_rate": 0.3,
        "response_mutate_power": 0.2,
        "response_replace_rate": 0.05,
        "weight_init_type": "uniform",
        "bias_init_type": "uniform",
        "enabled_default": "random",
        "enabled_rate_to_true_add": 0.1,
        "enabled_rate_to_false_add": 0.05,
        "conn_add_prob": 0.6,
        "node_add_prob": 0.4,
    },
    "DefaultStagnation": {"max_stagnation": 5},
}


def pseudo_fitness(genome: Genome) -> float:
    """Deterministic and genome-dependent: enabled weight sum, biases, a size term."""
    w = sum(c.weight for c in genome.connections.values() if c.enabled)
    b = sum(n.bias for n in genome.nodes.values())
    return math.tanh(0.1 * w) + 0.05 * math.tanh(b) + 0.01 * len(genome.nodes)


def _f(x: float | None) -> str:
    return "None" if x is None else float(x).hex()


def dump_generation(pop: Population) -> str:
    """Canonical text of everything that defines the population's current state."""
    parts = [f"gen {pop.generation}"]
    for g in pop.ask():
        nodes = ";".join(f"{k}:{_f(n.bias)},{_f(n.response)},{n.activation},{n.aggregation},"
                         f"{_f(n.time_constant)}" for k, n in g.nodes.items())
        conns = ";".join(f"{k}:{_f(c.weight)},{c.enabled},{c.innovation}"
                         for k, c in g.connections.items())
        parts.append(f"g {g.key} {_f(g.fitness)} N[{nodes}] C[{conns}]")
    for sid, s in pop.species.species.items():
        hist = ",".join(_f(x) for x in s.fitness_history)
        parts.append(f"s {sid} rep={s.representative.key} members={list(s.members)} "
                     f"created={s.created} improved={s.last_improved} fit={_f(s.fitness)} "
                     f"adj={_f(s.adjusted_fitness)} hist=[{hist}]")
    parts.append(f"g2s {sorted(pop.species.genome_to_species.items())}")
    t = pop.innovation
    parts.append(f"innov {t.global_counter} {t.next_node_key} next_genome="
                 f"{pop.reproduction.next_genome_key} next_species={pop.species.next_species_key}")
    parts.append(f"best {pop.best_genome.key if pop.best_genome else None}")
    parts.append(f"rng {hash_state(pop.rng.getstate())}")
    return "\n".join(parts)


def hash_state(state: object) -> str:
    return hashlib.sha256(repr(state).encode()).hexdigest()[:16]


def golden_digest(cfg: Config, seed: int, generations: int = GENERATIONS) -> str:
    """sha256 over the dumps of the initial population and of every following generation."""
    pop = Population(cfg, seed=seed)
    h = hashlib.sha256(dump_generation(pop).encode())
    for _ in range(generations):
        genomes = pop.ask()
        pop.tell([pseudo_fitness(g) for g in genomes])
        h.update(dump_generation(pop).encode())
    return h.hexdigest()


def published(pop_size: int, threshold: float | None = None, max_stagnation: int | None = None) -> Config:
    overrides: dict = {"NEAT": {"pop_size": pop_size}}
    if threshold is not None:  # many species: exercises speciation, culling and stagnation
        overrides["DefaultSpeciesSet"] = {"compatibility_threshold": threshold}
    if max_stagnation is not None:
        overrides["DefaultStagnation"] = {"max_stagnation": max_stagnation}
    return Config.from_ini(PUBLISHED).with_overrides(overrides)


def xor(pop_size: int, extra: dict | None = None) -> Config:
    overrides = {"NEAT": {"pop_size": pop_size, "no_fitness_termination": True}}
    for section, values in (extra or {}).items():
        overrides.setdefault(section, {}).update(values)
    return Config.from_ini(XOR).with_overrides(overrides)


CASES = {
    "published-pop50-seed0": (lambda: published(50), 0,
        "c43c4eead4e7dff538cf4de4cf23797456542a535bddccef7eb798852c9ebed6"),
    "published-pop50-seed7": (lambda: published(50), 7,
        "fba0766df5706c95dc48bc644348116d412343b58213cd34ed78a56a6d35fc01"),
    "published-pop50-thr1.5-stag8-seed2": (lambda: published(50, 1.5, 8), 2,
        "56e4ac3f3c718a37c18f84f938a686e697ddd4cf4255257100339e353764793a"),
    "published-pop50-thr0.5-seed2": (lambda: published(50, 0.5), 2,
        "f7c2b463cdd9ee53b347b6859a5b6d7a2eb2198dd5534982a288313c940123c7"),
    "xor-pop150-seed0": (lambda: xor(150), 0,
        "541c85e4dcd7604964295867cb7d11e953ff312e3c0f4096a98dbc1c35b31c65"),
    "xor-pop150-seed3": (lambda: xor(150), 3,
        "01c0507f94a3f4ec3273820cc02242e0e2e10854d8a8cd1eb00f85577018be74"),
    "xor-branchy-pop100-seed1": (lambda: xor(100, BRANCHY), 1,
        "21899c7736fc95e981e3df011a2e7020fe9672902115da61b8aaf7cecbdcaa7e"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_golden_digest(name):
    make_config, seed, expected = CASES[name]
    assert golden_digest(make_config(), seed) == expected


def test_golden_digest_survives_checkpoint(tmp_path):
    """Pickling mid-run (genes included) and resuming gives the same digest as running straight."""
    cfg = xor(100, BRANCHY)
    pop = Population(cfg, seed=1)
    h = hashlib.sha256(dump_generation(pop).encode())
    for gen in range(GENERATIONS):
        if gen in (10, 20):
            pop.save(tmp_path / "ckpt")
            pop = Population.restore(tmp_path / "ckpt")
        pop.tell([pseudo_fitness(g) for g in pop.ask()])
        h.update(dump_generation(pop).encode())
    assert h.hexdigest() == CASES["xor-branchy-pop100-seed1"][2]
