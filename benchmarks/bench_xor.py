"""XOR generations-to-solve: prosky.neat vs neat-python on the same config (tests/data/xor.ini).

Run from the repo root:  python benchmarks/bench_xor.py [--seeds 10] [--generations 300]
    [--skip-neat-python]
Prints a markdown table: solved seeds, median generations, ms per generation (with evaluation), wall.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from prosky.neat import Config, Population, node_evals, run_plan  # noqa: E402

XOR_INPUTS = [(0.0, 0.0), (0.0, 1.0), (1.0, 0.0), (1.0, 1.0)]
XOR_OUTPUTS = [0.0, 1.0, 1.0, 0.0]
CONFIG = os.path.join(os.path.dirname(__file__), "..", "tests", "data", "xor.ini")


def xor_fitness(net_activate) -> float:
    """4 minus the summed squared error over the four XOR cases."""
    f = 4.0
    for x, y in zip(XOR_INPUTS, XOR_OUTPUTS, strict=True):
        f -= (net_activate(x)[0] - y) ** 2
    return f


def run_prosky(seed: int, generations: int) -> int | None:
    """Generation index at which XOR is solved, or None."""
    cfg = Config.from_ini(CONFIG)
    pop = Population(cfg, seed=seed)

    def evaluate(genomes):  # one plan per genome, reused for the four cases (as neat-python's net)
        plans = [node_evals(g, cfg) for g in genomes]
        return [xor_fitness(lambda x, p=p: run_plan(p, cfg, x)) for p in plans]

    pop.run(evaluate, generations)
    return pop.generation if pop.done else None


def run_neat_python(seed: int, generations: int) -> int | None:
    """The same with neat-python (its Population(config, seed=...) seeds the global RNG)."""
    import neat

    cfg = neat.Config(neat.DefaultGenome, neat.DefaultReproduction, neat.DefaultSpeciesSet,
                      neat.DefaultStagnation, CONFIG)

    def evaluate(genomes, config):
        for _, g in genomes:
            net = neat.nn.FeedForwardNetwork.create(g, config)
            g.fitness = xor_fitness(net.activate)

    pop = neat.Population(cfg, seed=seed)
    try:
        pop.run(evaluate, generations)
    except Exception as e:  # neat-python may raise (e.g. spawn adjustment); count as unsolved
        print(f"neat-python seed {seed}: {type(e).__name__}: {e}", file=sys.stderr)
        return None
    best = pop.best_genome
    return pop.generation if best is not None and best.fitness >= cfg.fitness_threshold else None


def summarise(name: str, results: list[int | None], wall: float, limit: int) -> str:
    solved = [g for g in results if g is not None]
    med = statistics.median(solved) if solved else float("nan")
    med_all = statistics.median([float("inf") if g is None else g for g in results])
    total = sum(limit if g is None else g + 1 for g in results)
    return (f"| {name} | {len(solved)}/{len(results)} | {med:.1f} | {med_all:.1f} | "
            f"{1e3 * wall / total:.1f} | {wall:.1f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--generations", type=int, default=300)
    ap.add_argument("--skip-neat-python", action="store_true")
    args = ap.parse_args()
    runners = [("prosky.neat", run_prosky)]
    if not args.skip_neat_python:
        runners.append(("neat-python 2.0.0", run_neat_python))
    rows = []
    for name, fn in runners:
        t = time.perf_counter()
        res = [fn(s, args.generations) for s in range(args.seeds)]
        rows.append(summarise(name, res, time.perf_counter() - t, args.generations))
        print(f"{name}: {res}", file=sys.stderr)
    print(f"XOR (tests/data/xor.ini, pop 150, <= {args.generations} generations, "
          f"seeds 0..{args.seeds - 1})\n")
    print("| implementation | solved | median gens (solved) | median gens (unsolved = inf) "
          "| ms / generation | wall s |")
    print("|---|---|---|---|---|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
