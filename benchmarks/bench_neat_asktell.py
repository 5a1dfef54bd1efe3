"""Throughput of prosky.neat's ask/tell alone (no network evaluation) at several population sizes.

Run from the repo root:  python benchmarks/bench_neat_asktell.py [--generations 5] [--sizes 50 1000 10000]
    [--neat-python]   (also times neat-python 2.0.0 on the same configs)
Fitness is a cheap random number (a separate RNG), so the time is reproduction + mutation +
speciation + bookkeeping. Two configs: tests/data/xor.ini (2 in / 1 out, small genomes) and the
published prosky config (11 in / 32 out, full_direct: 352 initial connections per genome).
Prints a markdown table: median wall and mean CPU milliseconds per generation, genomes per second.
"""

from __future__ import annotations

import argparse
import os
import random
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from prosky.neat import Config, Population  # noqa: E402

ROOT = os.path.join(os.path.dirname(__file__), "..")
CONFIGS = {
    "xor.ini": os.path.join(ROOT, "tests", "data", "xor.ini"),
    "prosky-published.ini": "/work/shared/reference/prosky-published.ini",
}


def bench(path: str, pop_size: int, generations: int, seed: int = 0) -> tuple[float, float, int]:
    """(median wall s per generation, CPU s per generation, species at the end), ask/tell only."""
    cfg = Config.from_ini(path).with_overrides({"NEAT": {"pop_size": pop_size,
                                                         "no_fitness_termination": True}})
    pop = Population(cfg, seed=seed)
    fit_rng = random.Random(seed + 1)
    walls = []
    cpu0 = time.process_time()
    for _ in range(generations):
        t0 = time.perf_counter()
        genomes = pop.ask()
        pop.tell([fit_rng.random() for _ in genomes])
        walls.append(time.perf_counter() - t0)
    cpu = (time.process_time() - cpu0) / generations
    return statistics.median(walls), cpu, len(pop.species.species)


def bench_neat_python(path: str, pop_size: int, generations: int, seed: int = 0) -> tuple[float, float, int]:
    """The same measurement for neat-python 2.0.0 (its run loop with a random-fitness function)."""
    import neat

    cfg = neat.Config(neat.DefaultGenome, neat.DefaultReproduction, neat.DefaultSpeciesSet,
                      neat.DefaultStagnation, path)
    cfg.pop_size, cfg.no_fitness_termination = pop_size, True
    pop = neat.Population(cfg, seed=seed)
    fit_rng = random.Random(seed + 1)

    def evaluate(genomes, config):
        for _, g in genomes:
            g.fitness = fit_rng.random()

    walls = []
    cpu0 = time.process_time()
    for _ in range(generations):
        t0 = time.perf_counter()
        pop.run(evaluate, 1)
        walls.append(time.perf_counter() - t0)
    cpu = (time.process_time() - cpu0) / generations
    return statistics.median(walls), cpu, len(pop.species.species)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--generations", type=int, default=5)
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 1000, 10000])
    ap.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    ap.add_argument("--neat-python", action="store_true", help="also time neat-python 2.0.0")
    args = ap.parse_args()
    print(f"ask/tell only, {args.generations} generations after init, random fitness\n")
    print("| engine | config | pop | median wall ms / gen | CPU ms / gen | genomes / s (wall) | species |")
    print("|---|---|---|---|---|---|---|")
    engines = [("prosky.neat", bench)] + ([("neat-python", bench_neat_python)] if args.neat_python else [])
    for name in args.configs:
        if not os.path.exists(CONFIGS[name]):
            continue
        for size in args.sizes:
            for engine, fn in engines:
                wall, cpu, ns = fn(CONFIGS[name], size, args.generations)
                print(f"| {engine} | {name} | {size} | {wall * 1e3:.1f} | {cpu * 1e3:.1f} | "
                      f"{size / wall:,.0f} | {ns} |", flush=True)


if __name__ == "__main__":
    main()
