"""``TablePopulation``: the NEAT loop of ``prosky.neat.Population`` with the genomes held as gene tables.

Same ask/tell interface, config, species bookkeeping (``Species``, ``SpeciesSet``, ``Stagnation``
and the spawn rules of ``species_spawns`` are shared with the object engine) and genetic rules;
crossover, attribute mutation and distances run as array operations over the whole population,
which makes a generation's breeding cost grow with the number of genes far more slowly than the
object engine's per-gene Python loops. The random stream is a ``numpy.random.Generator``'s, so a
seed gives a different (equally distributed) run than the object engine's.

``ask()`` returns ``GenomeRows``, which ``PopulationModule.load`` (and so the trainer's evaluator)
reads directly; ``genome(i)`` and ``best_genome`` are object-engine ``Genome``s, for the champion.

Differences from the object engine beyond the stream: no ``ancestors``; the "Mean genetic
distance" info message averages the distances speciation computed (rep x genome pairs).
"""

from __future__ import annotations

import math
import random
from collections.abc import Iterator, Sequence

import numpy as np

from prosky.errors import as_integer
from prosky.neat.config import Config
from prosky.neat.genome import Genome, configure_new
from prosky.neat.innovation import InnovationTracker
from prosky.neat.population import (
    FITNESS_CRITERIA,
    AskTellLoop,
    CompleteExtinctionException,
    checked_fitnesses,
    checked_start,
)
from prosky.neat.reporting import ReporterSet
from prosky.neat.reproduction import species_spawns
from prosky.neat.species import SpeciesSet
from prosky.neat.stagnation import Stagnation
from prosky.neat.stats import mean, stdev
from prosky.neat.tables.gene_table import EMPTY, GeneTable, node_index
from prosky.neat.tables.speciation import speciate
from prosky.neat.tables.variation import crossover, mutate_attributes, mutate_structure


class GenomeRows:
    """The current generation: rows 0..len(keys)-1 of ``table``, genome keys aligned.

    Reads like the object engine's ``ask()`` list (``len``, iteration and ``rows[i]`` give object
    ``Genome``s, built on demand), while ``PopulationModule.load`` reads the arrays directly.
    """

    __slots__ = ("table", "keys")

    def __init__(self, table: GeneTable, keys: np.ndarray) -> None:
        self.table, self.keys = table, keys

    def __len__(self) -> int:
        return len(self.keys)

    def __getitem__(self, i: int) -> Genome:
        if not -len(self.keys) <= i < len(self.keys):
            raise IndexError(f"genome index {i} out of range for {len(self.keys)} genomes")
        i %= len(self.keys)
        return self.table.genome(i, int(self.keys[i]))

    def __iter__(self) -> Iterator[Genome]:
        return (self.table.genome(i, int(k)) for i, k in enumerate(self.keys.tolist()))

    def enabled_edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(enabled connections per genome [P], source [E], target [E], weight [E]), genome-major:
        what ``plan_population`` reads."""
        t, P = self.table, len(self.keys)
        live = t.conn_held()[:P] & t.c_en[:P]
        cells = np.flatnonzero(live)  # of the first P rows, so also of the whole arrays
        ranks = t.c_rank.reshape(-1)[cells]
        return live.sum(1), t.conn_in[ranks], t.conn_out[ranks], t.c_w.reshape(-1)[cells]

    def node_genes(self, p: np.ndarray, keys: np.ndarray, act_id: dict[str, int], agg_id: dict[str, int]):
        """(found, bias, response, activation id, aggregation id) of node ``keys[i]`` of genome ``p[i]``
        (ids -1 where the name is not in act_id / agg_id): what ``plan_population`` reads."""
        t = self.table
        node_keys = t.node_key[: t.N]
        order = np.argsort(node_keys, kind="stable")
        at = np.minimum(np.searchsorted(node_keys[order], keys), max(t.N - 1, 0))
        rank = np.where(node_keys[order[at]] == keys, order[at], -1) if t.N else np.full(len(keys), -1)
        distinct, slot = np.unique(p, return_inverse=True)
        at = node_index(t, distinct).cells(slot, np.where(rank >= 0, rank, EMPTY))
        found, at = at >= 0, np.maximum(at, 0)
        act = np.array([act_id.get(n, -1) for n in t.act_names], np.int64)[t.n_act.reshape(-1)[at]]
        agg = np.array([agg_id.get(n, -1) for n in t.agg_names], np.int64)[t.n_agg.reshape(-1)[at]]
        return found, t.n_bias.reshape(-1)[at], t.n_resp.reshape(-1)[at], act, agg

    def node_names(self, p: int, key: int) -> tuple[str, str]:
        """(activation, aggregation) of node ``key`` of genome ``p``."""
        t = self.table
        j = t.node_pos(p, t.node_rank[key])
        return t.act_names[t.n_act[p, j]], t.agg_names[t.n_agg[p, j]]


class RowsStack:
    """Several populations' ``GenomeRows`` as one batch for ``plan_population`` (genomes in order)."""

    def __init__(self, parts: Sequence[GenomeRows]) -> None:
        self.parts = list(parts)
        self.starts = np.cumsum([0] + [len(p) for p in self.parts])

    def __len__(self) -> int:
        return int(self.starts[-1])

    def enabled_edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The parts' ``enabled_edges``, concatenated."""
        edges = [p.enabled_edges() for p in self.parts]
        return tuple(np.concatenate([e[i] for e in edges]) for i in range(4))  # type: ignore[return-value]

    def node_genes(self, p: np.ndarray, keys: np.ndarray, act_id: dict[str, int], agg_id: dict[str, int]):
        """Each part answers for its own genomes."""
        part = np.searchsorted(self.starts, p, side="right") - 1
        out = [np.zeros(len(p), bool), np.zeros(len(p)), np.zeros(len(p)), np.zeros(len(p), np.int64),
               np.zeros(len(p), np.int64)]
        for i, rows in enumerate(self.parts):
            sel = np.flatnonzero(part == i)
            for o, v in zip(out, rows.node_genes(p[sel] - self.starts[i], keys[sel], act_id, agg_id),
                            strict=True):
                o[sel] = v
        return tuple(out)

    def node_names(self, p: int, key: int) -> tuple[str, str]:
        """(activation, aggregation) of node ``key`` of genome ``p``."""
        i = int(np.searchsorted(self.starts, p, side="right")) - 1
        return self.parts[i].node_names(p - int(self.starts[i]), key)


class Member:
    """A genome as a species member: its key, its row in the table, its fitness once evaluated."""

    __slots__ = ("key", "row", "fitness")

    def __init__(self, key: int, row: int) -> None:
        self.key, self.row = key, row
        self.fitness: float | None = None


class TablePopulation(AskTellLoop):
    """A NEAT population held as a ``GeneTable``, advanced by ask/tell like ``Population``."""

    def __init__(self, config: Config, seed: int | None = None) -> None:
        """A fresh generation 0; seed falls back to ``config.neat.seed``, then 0."""
        seed = checked_start(config, seed)
        self.config, self.seed = config, seed
        self.rng = np.random.default_rng(seed)
        self.reporters = ReporterSet()
        gc = config.genome
        self.innovation = InnovationTracker(next_node_key=gc.num_outputs + gc.num_hidden)
        self.stagnation = Stagnation(config.stagnation)
        self.fitness_criterion = FITNESS_CRITERIA[config.neat.fitness_criterion]
        self.next_genome_key = 1
        self.species = SpeciesSet(config.species_set)
        self.reps: dict[int, int] = {}  # species key -> table row of its representative
        self.generation = 0
        self._create_new()
        self._speciate()
        self.best_genome: Genome | None = None
        self.done = False
        self._started = False

    # ---- the generation ---------------------------------------------------------------------------
    @property
    def population(self) -> dict[int, Member]:
        """Genome key -> member (key, row, fitness), in row order."""
        return {m.key: m for m in self.members}

    def ask(self) -> GenomeRows:
        """The current generation's genomes (the order ``tell`` expects)."""
        if not self._started and not self.done:
            self._started = True
            self.reporters.start_generation(self.generation)
        return GenomeRows(self.table, self.keys)

    def genome(self, i: int) -> Genome:
        """The i-th genome of ``ask()`` as an object-engine ``Genome`` (with its fitness, if known);
        a negative i counts from the end, as in a list."""
        n = len(self.keys)
        k = as_integer(i)
        if k is None or not -n <= k < n:
            raise IndexError(f"i: must be a genome index in [-{n}, {n - 1}], got {i!r}")
        i = k % n  # (the table's rows past the population hold stale genes: never read them)
        return self.table.genome(i, int(self.keys[i]), self.members[i].fitness)

    def genomes(self) -> list[Genome]:
        """The current generation as object-engine ``Genome``s, in ``ask()`` order."""
        return [self.genome(i) for i in range(len(self.keys))]

    def sizes(self) -> tuple[list[int], list[int]]:
        """(node genes, enabled connection genes) of each genome, in ``ask()`` order."""
        nodes, conns = self.table.sizes(len(self.keys))
        return nodes.tolist(), conns.tolist()

    def tell(self, fitnesses: Sequence[float]) -> None:
        """Record fitnesses (aligned with ``ask()``) and, unless done, breed the next generation."""
        if self.done:
            raise RuntimeError("population is done (fitness threshold reached); no further generations")
        self.ask()
        values = checked_fitnesses(self.keys.tolist(), fitnesses)
        for m, v in zip(self.members, values, strict=True):
            m.fitness = v
        i = max(range(len(values)), key=values.__getitem__)  # first of the fittest, as Population
        improved = self.best_genome is None or values[i] > self.best_genome.fitness  # type: ignore[operator]
        best = self.genome(i) if improved or self.reporters.reporters else None
        self.reporters.post_evaluate(self.config, self.population, self.species, best)
        if improved:
            self.best_genome = best.copy()  # reporters got ``best`` itself
        if not self.config.neat.no_fitness_termination:
            if self.fitness_criterion(values) >= self.config.neat.fitness_threshold:
                self.reporters.found_solution(self.config, self.generation, best or self.genome(i))
                self.done = True
                return
        cfg = self.config
        if not self._reproduce():
            self.reporters.complete_extinction()
            if not cfg.neat.reset_on_extinction:
                raise CompleteExtinctionException(f"all species stagnated in generation {self.generation}")
            self.reps = {}
            self._create_new()
        self.reporters.post_reproduction(cfg, self.population, self.species)
        self._speciate()
        self.reporters.end_generation(cfg, self.population, self.species)
        self.generation += 1
        self._started = False

    # ---- creation and reproduction ----------------------------------------------------------------
    def _new_keys(self, n: int) -> list[int]:
        keys = list(range(self.next_genome_key, self.next_genome_key + n))
        self.next_genome_key += n
        return keys

    def _create_new(self) -> None:
        """pop_size genomes from the config's initial topology (the object engine's ``configure_new``)."""
        gc, n = self.config.genome, self.config.neat.pop_size
        rng = random.Random(int(self.rng.integers(1 << 62)))
        genomes = []
        for key in self._new_keys(n):
            g = Genome(key)
            configure_new(g, gc, self.innovation, rng)
            genomes.append(g)
        self.table = GeneTable.from_genomes(genomes, gc)
        self.keys = np.array([g.key for g in genomes], np.int64)
        self.members = [Member(int(k), r) for r, k in enumerate(self.keys)]

    def _reproduce(self) -> bool:
        """Breed the next generation into a new table (elites, children, then the species'
        representatives); False when every species stagnated."""
        cfg, rng = self.config, self.rng
        self.innovation.reset_generation()
        spawns = species_spawns(self.species, self.stagnation, cfg.reproduction, cfg.neat.pop_size,
                                self.generation, self.reporters)
        self.species.species = {}
        if not spawns:
            return False
        elitism, survival = cfg.reproduction.elitism, cfg.reproduction.survival_threshold
        elites: list[Member] = []
        fitter: list[int] = []
        other: list[int] = []
        order: list[tuple[int, int]] = []  # the object engine's order: per species, elites then children
        for s, spawn in spawns:
            spawn = max(spawn, elitism)
            old = sorted(s.members.values(), key=lambda m: (m.fitness, m.key), reverse=True)
            s.members = {}
            self.species.species[s.key] = s
            for m in old[:elitism]:
                order.append((0, len(elites)))
                elites.append(m)
                spawn -= 1
            if spawn <= 0:
                continue
            order += [(1, len(fitter) + j) for j in range(spawn)]
            parents = old[: max(2, int(math.ceil(survival * len(old))))]
            picks = rng.integers(len(parents), size=(2, spawn)).tolist()
            for i, j in zip(*picks, strict=True):
                a, b = parents[i], parents[j]
                if b.fitness >= a.fitness:  # the fitter parent first; genome2 on a tie
                    a, b = b, a
                fitter.append(a.row)
                other.append(b.row)
        sids = sorted(self.species.species)
        E, C = len(elites), len(fitter)
        old_table = self.table
        # children first (a slice of whole rows, bred in place), then the elites and representatives
        t = old_table.take(fitter + [m.row for m in elites] + [self.reps[sid] for sid in sids])
        crossover(t, slice(0, C), old_table, rng, other,  # children appear in fitter/other order
                  disable_prob=cfg.genome.enabled_crossover_disable_prob)
        mutate_structure(t, range(C), cfg.genome, self.innovation, rng)
        mutate_attributes(t, slice(0, C), cfg.genome, rng)
        # rows in the object engine's order (per species: elites, then children), representatives last;
        # the keys no row holds any more are dropped in the same pass
        rows = [C + i if kind == 0 else i for kind, i in order] + list(range(C + E, C + E + len(sids)))
        self.table = t.take(rows, compact=True)
        child_keys = self._new_keys(C)
        self.keys = np.array([elites[i].key if kind == 0 else child_keys[i] for kind, i in order], np.int64)
        self.members = [Member(int(k), r) for r, k in enumerate(self.keys)]
        for r, (kind, i) in enumerate(order):
            if kind == 0:  # an elite keeps its fitness until evaluated again, as in the object engine
                self.members[r].fitness = elites[i].fitness
        self.reps = {sid: E + C + j for j, sid in enumerate(sids)}
        return True

    # ---- speciation ---------------------------------------------------------------------------------
    def _speciate(self) -> None:
        self.reps, seen = speciate(self.table, self.keys, self.members, self.reps, self.species,
                                   self.generation, self.config)
        if self.reporters.reporters and len(self.keys) > 1:
            self.reporters.info(f"Mean genetic distance {mean(seen):.3f}, "
                                f"standard deviation {stdev(seen):.3f}")
