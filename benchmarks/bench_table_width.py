"""Why the table engine's NEAT cost grows faster than the population: the width of its gene arrays.

    python benchmarks/bench_table_width.py [--sizes 50 500 2000] [--generations 4] [--seed 0]

For each population size, a `TablePopulation` on the published config is told random fitnesses for
--generations generations; prints the connection and node columns of its table (the distinct genes
the population holds), rows x columns, and the milliseconds of each `tell`.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from prosky.neat import Config
from prosky.neat.tables import TablePopulation
from prosky.train.neat_trainer import PUBLISHED_INI


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 500, 2000])
    ap.add_argument("--generations", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    print("| pop | connection columns | node columns | rows x connection columns | tell ms per generation |")
    print("|---|---|---|---|---|")
    for pop in args.sizes:
        cfg = Config.from_ini(PUBLISHED_INI).replace(neat={"pop_size": pop})
        tp = TablePopulation(cfg, seed=args.seed)
        rng = np.random.default_rng(args.seed)
        times = []
        for _ in range(args.generations):
            t0 = time.perf_counter()
            tp.tell(rng.random(pop).tolist())
            times.append(1e3 * (time.perf_counter() - t0))
        t = tp.table
        tells = " / ".join(f"{x:.0f}" for x in times)
        print(f"| {pop} | {t.K} | {t.N} | {pop * t.K} | {tells} |", flush=True)


if __name__ == "__main__":
    main()
