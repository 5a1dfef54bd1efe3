"""Reporters: the only way the NEAT engine talks to the outside world (it never prints itself).

``Reporter`` mirrors neat-python's BaseReporter hooks. Differences: ``post_reproduction`` is
actually called (right after reproduction, before speciation; neat-python never calls it), and
``StdOutReporter`` writes to a stream given to it (stdout by default).
"""

from __future__ import annotations

import copy
import csv
import sys
import time
from typing import Any, TextIO

from prosky.neat.stats import mean, median2, stdev


class Reporter:
    """Base class with no-op hooks; subclass and override the ones you need."""

    def start_generation(self, generation: int) -> None:
        """A generation is about to be evaluated."""

    def end_generation(self, config: Any, population: dict, species_set: Any) -> None:
        """The next generation has been produced and speciated."""

    def post_evaluate(self, config: Any, population: dict, species_set: Any, best_genome: Any) -> None:
        """Fitnesses of the current generation are known."""

    def post_reproduction(self, config: Any, population: dict, species_set: Any) -> None:
        """Offspring exist (not yet speciated)."""

    def complete_extinction(self) -> None:
        """Every species stagnated."""

    def found_solution(self, config: Any, generation: int, best: Any) -> None:
        """The fitness threshold was met (or a no-termination run ended)."""

    def species_stagnant(self, sid: int, species: Any) -> None:
        """Species ``sid`` is removed for stagnation."""

    def info(self, msg: str) -> None:
        """A free-form progress message."""


class ReporterSet:
    """Dispatches every hook to the registered reporters, in registration order."""

    def __init__(self) -> None:
        self.reporters: list[Reporter] = []

    def add(self, reporter: Reporter) -> None:
        """Register a reporter."""
        self.reporters.append(reporter)

    def remove(self, reporter: Reporter) -> None:
        """Unregister a reporter."""
        self.reporters.remove(reporter)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_") or not hasattr(Reporter, name):
            raise AttributeError(name)

        def dispatch(*args: Any) -> None:
            for r in self.reporters:
                getattr(r, name)(*args)

        return dispatch


class StdOutReporter(Reporter):
    """Prints neat-python-style progress lines."""

    def __init__(self, show_species_detail: bool = True, stream: TextIO | None = None) -> None:
        self.show_species_detail = show_species_detail
        self.stream = stream
        self.generation: int | None = None
        self.generation_start_time = 0.0
        self.generation_times: list[float] = []
        self.num_extinctions = 0

    def _print(self, *args: Any) -> None:
        print(*args, file=self.stream if self.stream is not None else sys.stdout)

    def start_generation(self, generation: int) -> None:
        self.generation = generation
        self._print(f"\n ****** Running generation {generation} ****** \n")
        self.generation_start_time = time.perf_counter()

    def end_generation(self, config: Any, population: dict, species_set: Any) -> None:
        ng, ns = len(population), len(species_set.species)
        if self.show_species_detail:
            self._print(f"Population of {ng:d} members in {ns:d} species:")
            self._print("   ID   age  size   fitness   adj fit  stag")
            self._print("  ====  ===  ====  =========  =======  ====")
            for sid in sorted(species_set.species):
                s = species_set.species[sid]
                a = (self.generation or 0) - s.created
                f = "--" if s.fitness is None else f"{s.fitness:.3f}"
                af = "--" if s.adjusted_fitness is None else f"{s.adjusted_fitness:.3f}"
                st = (self.generation or 0) - s.last_improved
                self._print(f"  {sid:>4}  {a:>3}  {len(s.members):>4}  {f:>9}  {af:>7}  {st:>4}")
        else:
            self._print(f"Population of {ng:d} members in {ns:d} species")
        elapsed = time.perf_counter() - self.generation_start_time
        self.generation_times = (self.generation_times + [elapsed])[-10:]
        average = sum(self.generation_times) / len(self.generation_times)
        self._print(f"Total extinctions: {self.num_extinctions:d}")
        self._print(f"Generation time: {elapsed:.3f} sec ({average:.3f} average)")

    def post_evaluate(self, config: Any, population: dict, species_set: Any, best_genome: Any) -> None:
        fitnesses = [g.fitness for g in population.values()]
        sid = species_set.genome_to_species.get(best_genome.key, "?")
        self._print(f"Population's average fitness: {mean(fitnesses):3.5f} stdev: {stdev(fitnesses):3.5f}")
        self._print(f"Best fitness: {best_genome.fitness:3.5f} - size: {best_genome.size()!r} - "
                    f"species {sid} - id {best_genome.key}")

    def complete_extinction(self) -> None:
        self.num_extinctions += 1
        self._print("All species extinct.")

    def found_solution(self, config: Any, generation: int, best: Any) -> None:
        self._print(f"\nBest individual in generation {generation} meets fitness threshold - "
                    f"complexity: {best.size()!r}")

    def species_stagnant(self, sid: int, species: Any) -> None:
        if self.show_species_detail:
            self._print(f"\nSpecies {sid} with {len(species.members)} members is stagnated: removing it")

    def info(self, msg: str) -> None:
        self._print(msg)


class StatisticsReporter(Reporter):
    """Keeps each generation's best genome and per-species member fitnesses (neat-python's)."""

    def __init__(self) -> None:
        self.most_fit_genomes: list[Any] = []
        self.generation_statistics: list[dict[int, dict[int, float]]] = []

    def post_evaluate(self, config: Any, population: dict, species_set: Any, best_genome: Any) -> None:
        self.most_fit_genomes.append(copy.deepcopy(best_genome))
        self.generation_statistics.append(
            {sid: {k: g.fitness for k, g in s.members.items()} for sid, s in species_set.species.items()})

    def get_fitness_stat(self, f: Any) -> list[float]:
        """f over all member fitnesses, per generation."""
        return [f([v for sp in stats.values() for v in sp.values()]) for stats in self.generation_statistics]

    def get_fitness_mean(self) -> list[float]:
        """Per-generation mean fitness."""
        return self.get_fitness_stat(mean)

    def get_fitness_stdev(self) -> list[float]:
        """Per-generation fitness standard deviation."""
        return self.get_fitness_stat(stdev)

    def get_fitness_median(self) -> list[float]:
        """Per-generation median fitness."""
        return self.get_fitness_stat(median2)

    def best_genomes(self, n: int) -> list[Any]:
        """The n fittest per-generation bests."""
        return sorted(self.most_fit_genomes, key=lambda g: g.fitness, reverse=True)[:n]

    def best_unique_genomes(self, n: int) -> list[Any]:
        """The n fittest bests, one per genome key (latest copy kept)."""
        unique = {g.key: g for g in self.most_fit_genomes}
        return sorted(unique.values(), key=lambda g: g.fitness, reverse=True)[:n]

    def best_genome(self) -> Any:
        """The fittest genome seen."""
        return self.best_genomes(1)[0]

    def _species_keys(self) -> list[int]:
        return list(range(1, max((s for g in self.generation_statistics for s in g), default=0) + 1))

    def get_species_sizes(self) -> list[list[int]]:
        """Per generation, the size of species 1..max (0 where absent)."""
        keys = self._species_keys()
        return [[len(g.get(sid, {})) for sid in keys] for g in self.generation_statistics]

    def get_species_fitness(self, null_value: Any = "") -> list[list[Any]]:
        """Per generation, the mean member fitness of species 1..max (null_value where absent)."""
        keys = self._species_keys()
        return [[mean(g[sid].values()) if g.get(sid) else null_value for sid in keys]
                for g in self.generation_statistics]

    def save(self, prefix: str = "") -> None:
        """Write fitness_history.csv, speciation.csv and species_fitness.csv (neat-python's files)."""
        rows = zip([g.fitness for g in self.most_fit_genomes], self.get_fitness_mean(), strict=True)
        for name, data in (("fitness_history.csv", [list(r) for r in rows]),
                           ("speciation.csv", self.get_species_sizes()),
                           ("species_fitness.csv", self.get_species_fitness("NA"))):
            with open(prefix + name, "w", newline="") as f:
                csv.writer(f, delimiter=" ").writerows(data)
