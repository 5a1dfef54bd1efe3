"""Species stagnation, as neat-python 2.0.0's DefaultStagnation."""

from __future__ import annotations

import sys

from prosky.neat.sections import StagnationConfig
from prosky.neat.species import Species, SpeciesSet
from prosky.neat.stats import STAT_FUNCTIONS


class Stagnation:
    """Tracks each species' fitness and marks species that stopped improving."""

    def __init__(self, config: StagnationConfig) -> None:
        self.config = config
        self.species_fitness_func = STAT_FUNCTIONS[config.species_fitness_func]

    def update(self, species_set: SpeciesSet, generation: int) -> list[tuple[int, Species, bool]]:
        """(key, species, is_stagnant) for every species, in ascending species fitness.

        A species' fitness is ``species_fitness_func`` of its members'; it improved when that
        beats its best so far. Species not improved for ``max_stagnation`` generations are
        stagnant, except that the ``species_elitism`` fittest species never are, and marking
        stops once only ``species_elitism`` non-stagnant species would remain.
        """
        data = []
        for sid in sorted(species_set.species):
            s = species_set.species[sid]
            prev = max(s.fitness_history) if s.fitness_history else -sys.float_info.max
            s.fitness = self.species_fitness_func(s.get_fitnesses())
            s.fitness_history.append(s.fitness)
            s.adjusted_fitness = None
            if s.fitness > prev:
                s.last_improved = generation
            data.append((sid, s))
        data.sort(key=lambda x: x[1].fitness)  # stable: ties stay in key order
        result = []
        elitism = self.config.species_elitism
        num_non_stagnant = len(data)
        for idx, (sid, s) in enumerate(data):
            stagnant = False
            if num_non_stagnant > elitism:
                stagnant = generation - s.last_improved >= self.config.max_stagnation
            if len(data) - idx <= elitism:
                stagnant = False
            if stagnant:
                num_non_stagnant -= 1
            result.append((sid, s, stagnant))
        return result
