"""``Population``: the NEAT loop with an ask/tell interface (neat-python's Population.run, split).

One generation is ``genomes = pop.ask()``, evaluate them, ``pop.tell(fitnesses)``. ``tell`` does
what neat-python's loop body does after evaluation, in the same order: best genome, post_evaluate,
termination test, reproduction, extinction handling, speciation, end_generation, generation += 1.
All randomness comes from the population's own ``random.Random(seed)``.

Deliberate differences: ``best_genome`` is a copy taken when it was best (neat-python keeps a
reference, whose fitness a re-evaluated elite may later overwrite); fitnesses must be finite.
"""

from __future__ import annotations

import gc
import math
import os
import random
from collections.abc import Callable, Iterator, Mapping, Sequence, Sized
from contextlib import contextmanager

from prosky.errors import check_seed
from prosky.neat.config import Config
from prosky.neat.genome import Genome
from prosky.neat.innovation import InnovationTracker
from prosky.neat.reporting import Reporter, ReporterSet
from prosky.neat.reproduction import Reproduction
from prosky.neat.species import SpeciesSet
from prosky.neat.stagnation import Stagnation
from prosky.neat.stats import mean

FITNESS_CRITERIA: dict[str, Callable[[Sequence[float]], float]] = {"max": max, "min": min, "mean": mean}


@contextmanager
def _gc_paused() -> Iterator[None]:
    """Pause the cyclic garbage collector (if on) for the duration; restore it afterwards.

    Breeding a generation allocates one tracked object per gene (pop_size x genome size), and
    each allocation burst makes the collector re-scan every live gene several times, though the
    engine creates no reference cycles (old genomes are freed by reference counting). At
    pop 1000 that scanning was ~40% of ``tell``. Only timing changes: no object is kept alive
    longer than it would be otherwise, except cyclic garbage made meanwhile by reporters.
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def checked_fitnesses(keys: Sequence[int], fitnesses: Sequence[float]) -> list[float]:
    """The fitnesses as floats, one per genome key; a clear error for a wrong count or a bad value, or
    for what is no sequence (a {key: fitness} mapping would otherwise read as its keys)."""
    if isinstance(fitnesses, (Mapping, str, bytes)) or not isinstance(fitnesses, Sized) or \
            not hasattr(fitnesses, "__getitem__"):
        what = "a mapping" if isinstance(fitnesses, Mapping) else type(fitnesses).__name__
        raise TypeError(f"fitnesses: expected a sequence of {len(keys)} numbers aligned with ask(), got "
                        f"{what}" + (" (pass [mapping[k] for k in the keys of ask()'s genomes])"
                                     if isinstance(fitnesses, Mapping) else ""))
    if len(fitnesses) != len(keys):
        raise ValueError(f"got {len(fitnesses)} fitnesses for {len(keys)} genomes")
    values = []
    for key, f in zip(keys, fitnesses, strict=True):
        try:
            v = float(f)
        except (TypeError, ValueError):
            raise ValueError(f"fitness of genome {key} is {f!r}, not a number") from None
        if not math.isfinite(v):
            raise ValueError(f"fitness of genome {key} is {v!r}; fitness must be finite")
        values.append(v)
    return values


def checked_start(config: Config, seed: int | None) -> int:
    """The seed a population starts from (``seed``, else ``config.neat.seed``, else 0); a TypeError naming
    ``config`` unless it is a Config, a ValueError naming ``seed`` unless that is None or in [0, 2^63-1]."""
    if not isinstance(config, Config):
        raise TypeError(f"config: expected a prosky.neat.Config (Config.from_ini(path) reads an INI file), "
                        f"got {type(config).__name__}")
    check_seed("seed", seed)
    if seed is None:
        return config.neat.seed if config.neat.seed is not None else 0
    return int(seed)


class CompleteExtinctionException(Exception):
    """Every species stagnated and ``reset_on_extinction`` is False."""


class AskTellLoop:
    """What both NEAT engines share: reporters, pickling without them, ``run``, checkpoints."""

    reporters: ReporterSet

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["reporters"] = None  # reporters may hold files or writers; re-add after restore
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.reporters = ReporterSet()

    def add_reporter(self, reporter: Reporter) -> None:
        """Register a reporter."""
        self.reporters.add(reporter)

    def remove_reporter(self, reporter: Reporter) -> None:
        """Unregister a reporter."""
        self.reporters.remove(reporter)

    def run(self, evaluate: Callable[[list[Genome]], Sequence[float]],
            generations: int | None = None) -> Genome | None:
        """Up to ``generations`` ask/evaluate/tell rounds (None: until solved); returns best_genome.

        ``evaluate(genomes)`` returns their fitnesses in order (unlike neat-python's
        ``fitness_function(genome_items, config)``, which assigns them).
        """
        if self.config.neat.no_fitness_termination and generations is None:
            raise ValueError("cannot run without a generation limit when no_fitness_termination is set")
        k = 0
        while not self.done and (generations is None or k < generations):
            k += 1
            genomes = self.ask()
            self.tell(evaluate(genomes))
        if self.config.neat.no_fitness_termination and self.best_genome is not None:
            self.reporters.found_solution(self.config, self.generation, self.best_genome)
        return self.best_genome

    def save(self, path: str | os.PathLike[str]) -> None:
        """Checkpoint everything (config, genomes, species, innovations, RNG) atomically to path."""
        from prosky.neat.checkpoint import save_checkpoint

        save_checkpoint(self, path)

    @classmethod
    def restore(cls, path: str | os.PathLike[str]) -> AskTellLoop:
        """Load a checkpoint written by ``save``; continuing it equals the run that never stopped
        (the file holds whichever engine's population was saved)."""
        from prosky.neat.checkpoint import load_checkpoint

        return load_checkpoint(path)


class Population(AskTellLoop):
    """A NEAT population: genomes, species, innovation state and RNG, advanced by ask/tell."""

    def __init__(self, config: Config, seed: int | None = None) -> None:
        """A fresh generation 0; seed falls back to ``config.neat.seed``, then 0."""
        seed = checked_start(config, seed)
        self.config = config
        self.seed = seed
        self.rng = random.Random(seed)
        self.reporters = ReporterSet()
        gc = config.genome
        self.innovation = InnovationTracker(next_node_key=gc.num_outputs + gc.num_hidden)
        self.stagnation = Stagnation(config.stagnation)
        self.reproduction = Reproduction(config.reproduction, gc, self.stagnation, self.innovation)
        self.fitness_criterion = FITNESS_CRITERIA[config.neat.fitness_criterion]
        self.population: dict[int, Genome] = self.reproduction.create_new(config.neat.pop_size, self.rng)
        self.species = SpeciesSet(config.species_set)
        self.generation = 0
        self.species.speciate(gc, self.population, self.generation, self.reporters)
        self.best_genome: Genome | None = None
        self.done = False
        self._started = False

    def genomes(self) -> list[Genome]:
        """The current generation's genomes, in ``ask()`` order (the table engine has the same method)."""
        return list(self.population.values())

    def sizes(self) -> tuple[list[int], list[int]]:
        """(node genes, enabled connection genes) of each genome, in ``ask()`` order."""
        sizes = [g.size() for g in self.population.values()]
        return [n for n, _ in sizes], [c for _, c in sizes]

    def ask(self) -> list[Genome]:
        """The current generation's genomes, in a stable order (the order ``tell`` expects)."""
        if not self._started and not self.done:
            self._started = True
            self.reporters.start_generation(self.generation)
        return list(self.population.values())

    def tell(self, fitnesses: Sequence[float]) -> None:
        """Record fitnesses (aligned with ``ask()``) and, unless done, breed the next generation."""
        if self.done:
            raise RuntimeError("population is done (fitness threshold reached); no further generations")
        genomes = self.ask()
        values = checked_fitnesses([g.key for g in genomes], fitnesses)
        best = genomes[0]
        for g, v in zip(genomes, values, strict=True):
            g.fitness = v
            if v > best.fitness:  # type: ignore[operator]
                best = g
        self.reporters.post_evaluate(self.config, self.population, self.species, best)
        if self.best_genome is None or best.fitness > self.best_genome.fitness:  # type: ignore[operator]
            self.best_genome = best.copy()
        if not self.config.neat.no_fitness_termination:
            if self.fitness_criterion(values) >= self.config.neat.fitness_threshold:
                self.reporters.found_solution(self.config, self.generation, best)
                self.done = True
                return
        self._next_generation()

    def _next_generation(self) -> None:
        with _gc_paused():
            self._breed_and_speciate()

    def _breed_and_speciate(self) -> None:
        cfg = self.config
        self.population = self.reproduction.reproduce(self.species, cfg.neat.pop_size, self.generation,
                                                      self.rng, self.reporters)
        if not self.species.species:
            self.reporters.complete_extinction()
            if not cfg.neat.reset_on_extinction:
                raise CompleteExtinctionException(f"all species stagnated in generation {self.generation}")
            self.population = self.reproduction.create_new(cfg.neat.pop_size, self.rng)
        self.reporters.post_reproduction(cfg, self.population, self.species)
        self.species.speciate(cfg.genome, self.population, self.generation, self.reporters)
        self.reporters.end_generation(cfg, self.population, self.species)
        self.generation += 1
        self._started = False
