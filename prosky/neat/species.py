"""Speciation against representatives, as neat-python 2.0.0's DefaultSpeciesSet."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from prosky.neat.genome import Genome
from prosky.neat.reporting import ReporterSet
from prosky.neat.sections import GenomeConfig, SpeciesSetConfig
from prosky.neat.stats import mean, stdev


class Species:
    """A species: its representative, current members and fitness history."""

    def __init__(self, key: int, generation: int) -> None:
        self.key = key
        self.created = generation
        self.last_improved = generation
        self.representative: Genome | None = None
        self.members: dict[int, Genome] = {}
        self.fitness: float | None = None
        self.adjusted_fitness: float | None = None
        self.fitness_history: list[float] = []

    def update(self, representative: Genome, members: dict[int, Genome]) -> None:
        """Set a new representative and member dict."""
        self.representative = representative
        self.members = members

    def get_fitnesses(self) -> list[float]:
        """Member fitnesses in member order."""
        return [m.fitness for m in self.members.values()]  # type: ignore[misc]


class GenomeDistanceCache:
    """Memoised symmetric genome distances keyed by genome keys."""

    def __init__(self, config: GenomeConfig) -> None:
        self.distances: dict[tuple[int, int], float] = {}
        self.config = config

    def __call__(self, genome0: Genome, genome1: Genome) -> float:
        """distance(genome0, genome1), computed once per pair."""
        key = (genome0.key, genome1.key)
        d = self.distances.get(key)
        if d is None:
            d = genome0.distance(genome1, self.config)
            self.distances[key] = d
            self.distances[(genome1.key, genome0.key)] = d
        return d


class SpeciesSet:
    """All species, and which species each current genome belongs to."""

    def __init__(self, config: SpeciesSetConfig) -> None:
        self.config = config
        self.next_species_key = 1
        self.species: dict[int, Species] = {}
        self.genome_to_species: dict[int, int] = {}

    def speciate(self, genome_config: GenomeConfig, population: dict[int, Genome], generation: int,
                 reporters: ReporterSet | None = None) -> None:
        """Partition ``population`` into species, exactly as neat-python 2.0.0 does.

        Each existing species (in key order) takes as new representative the unassigned genome
        closest to its old one; then every other genome (in key order) joins the species with the
        closest new representative if that distance is below ``compatibility_threshold`` (first
        such species on ties), else founds a new species.
        """
        threshold = self.config.compatibility_threshold
        unspeciated = dict.fromkeys(sorted(population))
        distances = GenomeDistanceCache(genome_config)
        new_reps: dict[int, int] = {}
        new_members: dict[int, list[int]] = {}
        for sid in sorted(self.species):
            rep = self.species[sid].representative
            best_d, best_id = None, None
            for gid in unspeciated:
                d = distances(rep, population[gid])  # type: ignore[arg-type]
                if best_d is None or d < best_d:
                    best_d, best_id = d, gid
            if best_id is None:
                break
            new_reps[sid] = best_id
            new_members[sid] = [best_id]
            del unspeciated[best_id]
        for gid in unspeciated:
            g = population[gid]
            best_d, best_sid = None, None
            for sid, rid in new_reps.items():
                d = distances(population[rid], g)
                if d < threshold and (best_d is None or d < best_d):
                    best_d, best_sid = d, sid
            if best_sid is None:
                best_sid = self.next_species_key
                self.next_species_key += 1
                new_reps[best_sid] = gid
                new_members[best_sid] = [gid]
            else:
                new_members[best_sid].append(gid)
        self.install(new_reps, new_members, population, generation)
        if reporters is not None and reporters.reporters and len(population) > 1:
            values = list(distances.distances.values())
            reporters.info(f"Mean genetic distance {mean(values):.3f}, "
                           f"standard deviation {stdev(values):.3f}")

    def install(self, new_reps: Mapping[int, int], new_members: Mapping[int, list[int]],
                population: Mapping[int, Any], generation: int) -> None:
        """Make the outcome of a speciation current: species key -> representative's genome key, species
        key -> member genome keys (in order), genome key -> the object stored as member. Species without
        a representative go (only if there were more species than genomes); new keys get a Species."""
        for sid in [sid for sid in self.species if sid not in new_reps]:
            del self.species[sid]
        self.genome_to_species = {}
        for sid in sorted(new_reps):
            s = self.species.get(sid)
            if s is None:
                s = self.species[sid] = Species(sid, generation)
            members = new_members[sid]
            for gid in members:
                self.genome_to_species[gid] = sid
            s.update(population[new_reps[sid]], {gid: population[gid] for gid in members})

    def get_species_id(self, genome_key: int) -> int:
        """The species key of a current genome."""
        return self.genome_to_species[genome_key]

    def get_species(self, genome_key: int) -> Species:
        """The species of a current genome."""
        return self.species[self.genome_to_species[genome_key]]
