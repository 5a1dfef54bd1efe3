"""Why the table engine's NEAT cost grows faster than the population: the width of its gene arrays.

    python benchmarks/bench_table_width.py [--sizes 50 500 2000] [--generations 4] [--seed 0]
        [--baseline-ref REF]

For each population size, a `TablePopulation` on the published config is told random fitnesses for
--generations generations; prints the connection and node columns of its table (the distinct genes
the population holds), rows x columns, and the milliseconds of each `tell`. With --baseline-ref, a
second population breeds with REF's prosky/neat/tables/variation.py (crossover and mutation), the
two told the same fitnesses generation by generation, interleaved (which goes first alternates), and
the table adds REF's tell times and the median ratio.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from bench_load import module_at

import prosky.neat.tables.population as table_population
from prosky.neat import Config
from prosky.neat.tables import TablePopulation
from prosky.train.neat_trainer import PUBLISHED_INI

VARIATION = ("crossover", "mutate_attributes", "mutate_structure")


def timed_tell(tp: TablePopulation, fitness: list[float], variation) -> float:
    """Milliseconds of one ``tell`` breeding with ``variation``'s crossover and mutations."""
    for name in VARIATION:
        setattr(table_population, name, getattr(variation, name))
    t0 = time.perf_counter()
    tp.tell(fitness)
    return 1e3 * (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 500, 2000])
    ap.add_argument("--generations", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--baseline-ref", default=None)
    args = ap.parse_args(argv)
    import prosky.neat.tables.variation as here

    base = module_at(args.baseline_ref, "prosky/neat/tables/variation.py") if args.baseline_ref else None
    extra = f" {args.baseline_ref} tell ms | {args.baseline_ref} / this tree (median) |" if base else ""
    print("| pop | connection columns | node columns | rows x connection columns | tell ms per generation |"
          + extra)
    print("|---" * (5 + 2 * bool(base)) + "|")
    for pop in args.sizes:
        cfg = Config.from_ini(PUBLISHED_INI).replace(neat={"pop_size": pop})
        runs = [(TablePopulation(cfg, seed=args.seed), here, [])]
        if base:
            runs.append((TablePopulation(cfg, seed=args.seed), base, []))
        rng = np.random.default_rng(args.seed)
        for g in range(args.generations):
            fitness = rng.random(pop).tolist()
            for tp, variation, times in runs[:: 1 if g % 2 == 0 else -1]:
                times.append(timed_tell(tp, fitness, variation))
        for name in VARIATION:
            setattr(table_population, name, getattr(here, name))
        t, times = runs[0][0].table, runs[0][2]
        row = f"| {pop} | {t.K} | {t.N} | {pop * t.K} | {' / '.join(f'{x:.0f}' for x in times)} |"
        if base:
            b = runs[1][2]
            ratio = statistics.median(b) / statistics.median(times)
            row += f" {' / '.join(f'{x:.0f}' for x in b)} | {ratio:.2f}x |"
        print(row, flush=True)


if __name__ == "__main__":
    main()
