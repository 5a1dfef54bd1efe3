"""Fitness sharing, spawn allocation and offspring, as neat-python 2.0.0's DefaultReproduction.

Deliberate differences from neat-python 2.0.0, both so every generation has exactly
``pop_size`` genomes: (1) ``adjust_spawn_exact`` keeps trimming the largest species round after
round until the total fits (neat-python gives up after one round and raises); (2) when more
species survive than ``pop_size // max(min_species_size, elitism)`` can feed, the species with
the lowest mean fitness are culled (reported through ``info``) instead of raising.
"""

from __future__ import annotations

import math
import random

from prosky.neat.genome import Genome, configure_crossover, configure_new
from prosky.neat.innovation import InnovationTracker
from prosky.neat.mutation import MutationPlan, mutate
from prosky.neat.reporting import ReporterSet
from prosky.neat.sections import GenomeConfig, ReproductionConfig
from prosky.neat.species import Species, SpeciesSet
from prosky.neat.stagnation import Stagnation
from prosky.neat.stats import mean


def compute_spawn(adjusted_fitness: list[float], previous_sizes: list[int], pop_size: int,
                  min_species_size: int) -> list[int]:
    """neat-python's spawn amounts: move halfway to the fitness-proportional share, then normalise."""
    af_sum = sum(adjusted_fitness)
    amounts = []
    for af, ps in zip(adjusted_fitness, previous_sizes, strict=True):
        s = max(min_species_size, af / af_sum * pop_size) if af_sum > 0 else min_species_size
        d = (s - ps) * 0.5
        c = int(round(d))
        spawn = ps
        if abs(c) > 0:
            spawn += c
        elif d > 0:
            spawn += 1
        elif d < 0:
            spawn -= 1
        amounts.append(spawn)
    norm = pop_size / sum(amounts)
    return [max(min_species_size, int(round(n * norm))) for n in amounts]


def adjust_spawn_exact(amounts: list[int], pop_size: int, min_species_size: int) -> list[int]:
    """Make the amounts sum to ``pop_size``: extras to the smallest first, cuts from the largest."""
    amounts = list(amounts)
    diff = pop_size - sum(amounts)
    if diff == 0:
        return amounts
    if len(amounts) * min_species_size > pop_size:
        raise ValueError(f"{len(amounts)} species x min size {min_species_size} > pop_size {pop_size}")
    order = sorted(range(len(amounts)), key=lambda i: amounts[i], reverse=diff < 0)
    i = 0
    while diff > 0:
        amounts[order[i]] += 1
        diff -= 1
        i = (i + 1) % len(order)
    while diff < 0:
        idx = order[i]
        if amounts[idx] > min_species_size:
            amounts[idx] -= 1
            diff += 1
        i = (i + 1) % len(order)
    return amounts


def species_spawns(species_set: SpeciesSet, stagnation: Stagnation, config: ReproductionConfig,
                   pop_size: int, generation: int, reporters: ReporterSet) -> list[tuple[Species, int]]:
    """The surviving species and how many genomes each spawns ([] when every species stagnated).

    neat-python's order: stagnation (reported per species), then (prosky's) culling of the species
    there is no room for, adjusted fitness per species, spawn amounts made to sum to ``pop_size``.
    Shared by the object and the table engine.
    """
    remaining: list[Species] = []
    for sid, s, stagnant in stagnation.update(species_set, generation):
        if stagnant:
            reporters.species_stagnant(sid, s)
        else:
            remaining.append(s)
    if not remaining:
        return []
    elitism = config.elitism
    min_size = max(config.min_species_size, elitism)
    room = max(1, pop_size // min_size)
    if len(remaining) > room:
        ranked = sorted(remaining, key=lambda s: mean(s.get_fitnesses()), reverse=True)
        keep = {s.key for s in ranked[:room]}
        culled = [s.key for s in remaining if s.key not in keep]
        remaining = [s for s in remaining if s.key in keep]
        reporters.info(f"Culled {len(culled)} weakest species (no room for more than {room}): {culled}")
    fitnesses = [f for s in remaining for f in s.get_fitnesses()]
    min_fitness, max_fitness = min(fitnesses), max(fitnesses)
    fitness_range = max(1.0, max_fitness - min_fitness)
    for s in remaining:
        s.adjusted_fitness = (mean(s.get_fitnesses()) - min_fitness) / fitness_range
    adjusted = [s.adjusted_fitness for s in remaining]
    reporters.info(f"Average adjusted fitness: {mean(adjusted):.3f}")
    previous_sizes = [len(s.members) for s in remaining]
    spawn_amounts = compute_spawn(adjusted, previous_sizes, pop_size, min_size)  # type: ignore[arg-type]
    spawn_amounts = adjust_spawn_exact(spawn_amounts, pop_size, min_size)
    return list(zip(remaining, spawn_amounts, strict=True))


class Reproduction:
    """Creates genomes from scratch or from the previous generation's species."""

    def __init__(self, config: ReproductionConfig, genome_config: GenomeConfig,
                 stagnation: Stagnation, tracker: InnovationTracker) -> None:
        self.config = config
        self.genome_config = genome_config
        self.stagnation = stagnation
        self.tracker = tracker
        self.next_genome_key = 1
        self.ancestors: dict[int, tuple[int, ...]] = {}
        """Parent keys of the genomes made by the latest call (neat-python keeps all of history)."""

    def _new_key(self) -> int:
        key = self.next_genome_key
        self.next_genome_key += 1
        return key

    def create_new(self, num_genomes: int, rng: random.Random) -> dict[int, Genome]:
        """``num_genomes`` fresh genomes from the config's initial topology."""
        genomes = {}
        self.ancestors = {}
        for _ in range(num_genomes):
            g = Genome(self._new_key())
            configure_new(g, self.genome_config, self.tracker, rng)
            genomes[g.key] = g
            self.ancestors[g.key] = ()
        return genomes

    def reproduce(self, species_set: SpeciesSet, pop_size: int, generation: int,
                  rng: random.Random, reporters: ReporterSet) -> dict[int, Genome]:
        """The next generation (exactly ``pop_size`` genomes), or {} when every species stagnated."""
        self.tracker.reset_generation()
        self.ancestors = {}
        spawns = species_spawns(species_set, self.stagnation, self.config, pop_size, generation, reporters)
        species_set.species = {}
        if not spawns:
            return {}
        elitism = self.config.elitism
        new_population: dict[int, Genome] = {}
        plan = MutationPlan.of(self.genome_config)
        disable_prob = self.genome_config.enabled_crossover_disable_prob
        for s, spawn in spawns:
            spawn = max(spawn, elitism)
            old_members = list(s.members.items())
            s.members = {}
            species_set.species[s.key] = s
            old_members.sort(reverse=True, key=lambda x: (x[1].fitness, x[0]))
            for gid, m in old_members[:elitism]:
                new_population[gid] = m
                spawn -= 1
            if spawn <= 0:
                continue
            cutoff = max(2, int(math.ceil(self.config.survival_threshold * len(old_members))))
            parents = old_members[:cutoff]
            for _ in range(spawn):
                id1, parent1 = rng.choice(parents)
                id2, parent2 = rng.choice(parents)
                child = Genome(self._new_key())
                configure_crossover(child, parent1, parent2, rng, disable_prob)
                mutate(child, self.genome_config, self.tracker, rng, plan)
                new_population[child.key] = child
                self.ancestors[child.key] = (id1, id2)
        return new_population
