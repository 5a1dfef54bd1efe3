"""Planning a population for the tensors (``plan_population``, the CPU half of ``PopulationModule.load``)
early and late in a run, optionally A/B against the same function at another git revision.

    python benchmarks/bench_load.py [--generations 0 300] [--baseline-ref REF] [--repeats 5]

Genomes: the published config at pop 50, evolved by ask/tell with random fitness (reproduction,
crossover and mutation as in training; random fitness keeps it cheap). Late in a run most connection
genes are disabled: the table shows how many of them each genome holds and how many are enabled.
With --baseline-ref, REF's prosky/neat/population_plan.py is loaded beside this tree's and both are
timed interleaved on the same genomes, after checking that they plan them identically.
"""

from __future__ import annotations

import argparse
import atexit
import importlib.util
import random
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from prosky.neat import Config, Population
from prosky.neat import population_plan as current

ROOT = Path(__file__).resolve().parents[1]
PUBLISHED = ROOT / "prosky" / "data" / "prosky-published.ini"


def genomes_at(config: Config, generation: int, seed: int = 0) -> list:
    """The population after `generation` ask/tell rounds with random fitness."""
    pop = Population(config, seed=seed)
    rng = random.Random(seed + 1)
    for _ in range(generation):
        pop.tell([rng.random() for _ in pop.ask()])
    return pop.ask()


def module_at(ref: str, relpath: str = "prosky/neat/population_plan.py"):
    """The file `relpath` as of git revision `ref`, imported under another name."""
    text = subprocess.run(["git", "show", f"{ref}:{relpath}"], cwd=ROOT, check=True,
                          capture_output=True, text=True).stdout
    name = Path(relpath).stem + "_baseline"
    path = Path(tempfile.mkdtemp()) / f"{name}.py"
    atexit.register(shutil.rmtree, path.parent, True)
    path.write_text(text)
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def best_ms(plan, genomes: list, keys: tuple, repeats: int, calls: int = 10) -> float:
    """Best of `repeats` blocks of `calls` calls of plan(genomes, *keys), milliseconds per call."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            plan(genomes, *keys)
        best = min(best, (time.perf_counter() - t0) / calls * 1e3)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, nargs="+", default=[0, 300])
    ap.add_argument("--baseline-ref", default=None)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    config = Config.from_ini(PUBLISHED)
    keys = (list(config.genome.input_keys), list(config.genome.output_keys), {"identity": 0, "relu": 1},
            {"sum": 0})
    base = module_at(args.baseline_ref) if args.baseline_ref else None
    head = "| generation | genes / genome | enabled / genome | this tree ms |"
    print(head + (f" {args.baseline_ref} ms | ratio |" if base else ""))
    print("|---" * (4 + 2 * bool(base)) + "|")
    for gen in args.generations:
        genomes = genomes_at(config, gen)
        genes = statistics.fmean(len(g.connections) for g in genomes)
        enabled = statistics.fmean(sum(c.enabled for c in g.connections.values()) for g in genomes)
        row = f"| {gen} | {genes:.0f} | {enabled:.1f} |"
        if base is None:
            print(f"{row} {best_ms(current.plan_population, genomes, keys, args.repeats):.2f} |")
            continue
        a, b = current.plan_population(genomes, *keys), base.plan_population(genomes, *keys)
        for x, y in zip(a, b, strict=True):
            assert np.array_equal(x, y), "the two revisions plan the genomes differently"
        ours, theirs = [], []
        for _ in range(args.repeats):  # interleaved, so a change of machine load hits both
            ours.append(best_ms(current.plan_population, genomes, keys, 1))
            theirs.append(best_ms(base.plan_population, genomes, keys, 1))
        print(f"{row} {min(ours):.2f} | {min(theirs):.2f} | {min(theirs) / min(ours):.2f}x |", flush=True)


if __name__ == "__main__":
    sys.exit(main())
