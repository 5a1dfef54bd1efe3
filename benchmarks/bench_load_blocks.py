"""Loading a population into equal blocks: the padding rows as tensor copies against planned genome copies.

    python benchmarks/bench_load_blocks.py [--sizes 101:51 500:250 5000:834] [--baseline-ref f74f6a3]
        [--rounds 8]

A blocked evaluation (`PopulationEvaluator`) loads P genomes into R = blocks x block rows, the rows past
the genomes holding copies of the last one. This tree writes the P genomes, then copies the last row
(`PopulationModule.load(genomes, population=R)`); REF (default f74f6a3, the last revision that did so)
planned R genomes, the copies included (its `padded_population`, from REF's
prosky/neat/population_plan.py). Each size is P:block, by default blocks the evaluator picks on this
2-core CPU (2 processes from 100 genomes, blocks of at most 1,000): 51 for 101 genomes (one padding
row), 250 for 500 (none: the control) and 834 for 5,000 (4 rows). Genomes: the published config's
table engine after 3 generations of random fitness. Both ways are checked to fill identical buffers,
then timed alternately in one process (--rounds each); prints the medians.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_load import module_at  # noqa: E402

from prosky.neat.batched_population import PopulationModule  # noqa: E402
from prosky.neat.tables import TablePopulation  # noqa: E402
from prosky.sim import presets  # noqa: E402
from prosky.train.evaluator import MIN_DEPTH, MIN_HIDDEN  # noqa: E402
from prosky.train.neat_trainer import neat_config_for  # noqa: E402

# This measures the load against block sizes through torch.compile, as its earlier
# readings did: no episode packages (prosky.train.episode_cache), nor builders at its exit or its
# workers'.
os.environ["PROSKY_EPISODE_CACHE"] = "0"


def genomes_of(pop_size: int):
    """The published config's table-engine population after 3 generations of random fitness."""
    cfg = neat_config_for(presets.reference_code(), pop_size=pop_size)
    pop, rng = TablePopulation(cfg, seed=0), np.random.default_rng(0)
    for _ in range(3):
        pop.ask()
        pop.tell(rng.random(pop_size).tolist())
    return cfg, pop.ask()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=["101:51", "500:250", "5000:834"])
    ap.add_argument("--baseline-ref", default="f74f6a3")
    ap.add_argument("--rounds", type=int, default=8)
    args = ap.parse_args()
    try:
        sizes = [tuple(int(v) for v in s.split(":")) for s in args.sizes]
    except ValueError:
        ap.error(f"--sizes: expected P:block pairs of integers, got {args.sizes}")
    if any(len(s) != 2 or min(s) < 1 or s[1] > s[0] for s in sizes) or args.rounds < 1:
        ap.error("--sizes: P:block with 1 <= block <= P; --rounds >= 1")
    torch.set_num_threads(1)
    try:
        base = module_at(args.baseline_ref)
    except subprocess.CalledProcessError:
        ap.error(f"--baseline-ref: git has no prosky/neat/population_plan.py at {args.baseline_ref!r}")
    if not hasattr(base, "padded_population"):
        ap.error(f"--baseline-ref: {args.baseline_ref} has no padded_population (it must predate 337c43b)")
    print(f"| genomes | block | rows | rows as tensor copies ms | planned copies ({args.baseline_ref}) ms "
          "| ratio |")
    print("|---|---|---|---|---|---|")
    for P, block in sizes:
        cfg, genomes = genomes_of(P)
        rows = -(-P // block) * block
        kw = {"min_depth": MIN_DEPTH, "min_hidden": MIN_HIDDEN}
        ours = PopulationModule(genomes, cfg, population=rows, **kw)
        theirs = PopulationModule(base.padded_population(genomes, block), cfg, **kw)
        for (name, x), y in zip(ours.named_buffers(), theirs.buffers(), strict=True):
            assert torch.equal(x, y), f"the two ways fill {name} differently"
        new, old = [], []
        for _ in range(args.rounds):  # alternating, so a change of machine load hits both
            t = time.perf_counter()
            ours.load(genomes, population=rows)
            new.append(time.perf_counter() - t)
            t = time.perf_counter()
            theirs.load(base.padded_population(genomes, block))
            old.append(time.perf_counter() - t)
        a, b = statistics.median(new) * 1e3, statistics.median(old) * 1e3
        print(f"| {P} | {block} | {rows} | {a:.1f} | {b:.1f} | {b / a:.2f}x |", flush=True)


if __name__ == "__main__":
    main()
