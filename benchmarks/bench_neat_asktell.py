"""Throughput of prosky.neat's ask/tell alone (no network evaluation) at several population sizes.

Run from the repo root:  python benchmarks/bench_neat_asktell.py [--generations 5] [--sizes 50 1000 10000]
    [--configs xor.ini prosky-published.ini]
    [--neat-python]   (also times neat-python 2.0.0 on the same configs)
    [--baseline-ref REF [--repeats 3]]   (A/B against prosky/neat as committed at git REF, e.g.
                      HEAD: both engines in this process, runs interleaved, plus a check that
                      both end in the same population state)
Fitness is a cheap random number (a separate RNG), so the time is reproduction + mutation +
speciation + bookkeeping. Two configs: tests/data/xor.ini (2 in / 1 out, small genomes) and the
published prosky config (11 in / 32 out, full_direct: 352 initial connections per genome).
Prints a markdown table: median wall and mean CPU milliseconds per generation, genomes per second.
"""

from __future__ import annotations

import argparse
import atexit
import hashlib
import importlib
import io
import os
import random
import shutil
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from prosky.neat import Config, Population  # noqa: E402

ROOT = os.path.join(os.path.dirname(__file__), "..")
CONFIGS = {
    "xor.ini": os.path.join(ROOT, "tests", "data", "xor.ini"),
    "prosky-published.ini": os.path.join(ROOT, "prosky", "data", "prosky-published.ini"),
}


def bench(path: str, pop_size: int, generations: int, seed: int = 0, engine=None) -> tuple[float, float, int]:
    """(median wall s per generation, CPU s per generation, species at the end), ask/tell only."""
    walls, cpu, pop = _timed_run(engine, path, pop_size, generations, seed)
    return statistics.median(walls), cpu, len(pop.species.species)


def _timed_run(engine, path: str, pop_size: int, generations: int, seed: int):
    """(wall s of each generation, CPU s per generation, final population) of one seeded run."""
    config_cls, population_cls = (Config, Population) if engine is None else (engine.Config,
                                                                              engine.Population)
    cfg = config_cls.from_ini(path).with_overrides({"NEAT": {"pop_size": pop_size,
                                                             "no_fitness_termination": True}})
    pop = population_cls(cfg, seed=seed)
    fit_rng = random.Random(seed + 1)
    walls = []
    cpu0 = time.process_time()
    for _ in range(generations):
        t0 = time.perf_counter()
        genomes = pop.ask()
        pop.tell([fit_rng.random() for _ in genomes])
        walls.append(time.perf_counter() - t0)
    return walls, (time.process_time() - cpu0) / generations, pop


def _state_digest(pop) -> str:
    """sha256 of every genome (floats exact), the species membership and the RNG state."""
    parts = [repr((g.key, g.fitness, [(k, n.bias.hex(), n.response.hex(), n.activation, n.aggregation)
                                      for k, n in g.nodes.items()],
                   [(k, c.weight.hex(), c.enabled, c.innovation) for k, c in g.connections.items()]))
             for g in pop.ask()]
    parts.append(repr(sorted((sid, list(s.members)) for sid, s in pop.species.species.items())))
    parts.append(repr(pop.rng.getstate()))
    return hashlib.sha256("".join(parts).encode()).hexdigest()


def load_baseline(ref: str):
    """prosky/neat as committed at git ``ref``, imported as a separate package ``neat_baseline``."""
    tar = subprocess.run(["git", "-C", ROOT, "archive", ref, "prosky/neat"], check=True,
                         capture_output=True).stdout
    folder = tempfile.mkdtemp(prefix="neat-baseline-")
    atexit.register(shutil.rmtree, folder, True)  # (the package is in memory once imported)
    with tarfile.open(fileobj=io.BytesIO(tar)) as t:
        t.extractall(folder, filter="data")
    package = os.path.join(folder, "neat_baseline")
    os.rename(os.path.join(folder, "prosky", "neat"), package)
    for name in os.listdir(package):
        if name.endswith(".py"):
            file = os.path.join(package, name)
            with open(file) as f:
                text = f.read()
            with open(file, "w") as f:
                f.write(text.replace("prosky.neat", "neat_baseline"))
    sys.path.insert(0, folder)
    return importlib.import_module("neat_baseline")


def compare(baseline, path: str, pop_size: int, generations: int, repeats: int) -> tuple[float, float, bool]:
    """(baseline median wall s / gen, working-tree median, same final state), runs interleaved."""
    walls: dict[str, list[float]] = {"baseline": [], "tree": []}
    digests: dict[str, set[str]] = {"baseline": set(), "tree": set()}
    for rep in range(repeats):
        for name in ("baseline", "tree") if rep % 2 == 0 else ("tree", "baseline"):
            w, _, pop = _timed_run(baseline if name == "baseline" else None, path, pop_size, generations, 0)
            walls[name] += w
            digests[name].add(_state_digest(pop))
    same = len(digests["tree"]) == 1 and digests["tree"] == digests["baseline"]
    return statistics.median(walls["baseline"]), statistics.median(walls["tree"]), same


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
    ap.add_argument("--baseline-ref", help="A/B against prosky/neat at this git ref instead")
    ap.add_argument("--repeats", type=int, default=3, help="interleaved runs per engine (A/B mode)")
    args = ap.parse_args()
    if args.baseline_ref:
        baseline = load_baseline(args.baseline_ref)
        print(f"A/B: prosky/neat at {args.baseline_ref} vs working tree, {args.generations} generations x "
              f"{args.repeats} runs each, interleaved; load average {os.getloadavg()}\n")
        print("| config | pop | baseline median ms / gen | working tree | speed-up | same final state |")
        print("|---|---|---|---|---|---|")
        for name in args.configs:
            for size in args.sizes:
                old, new, same = compare(baseline, CONFIGS[name], size, args.generations, args.repeats)
                print(f"| {name} | {size} | {old * 1e3:.2f} | {new * 1e3:.2f} | {old / new:.2f}x | {same} |",
                      flush=True)
        print(f"\nload average {os.getloadavg()}")
        return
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
