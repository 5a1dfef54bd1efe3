"""Per-call time of the compiled population forward: P = 50, 500, 5000 genomes, eager vs torch.compile.

    python benchmarks/bench_forward.py [--out runs/bench_forward.json] [--sizes 50 500 5000]
        [--envs 1] [--mutations 50]

Genomes: the published config (11 inputs, 32 outputs, identity/relu, sum), 50 genomes mutated by the
real engine (hidden nodes, disabled genes), tiled to P. Prints a markdown table; writes JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import random
import statistics
import time
from pathlib import Path

import torch

from prosky.neat.batched_population import PopulationModule, population_forward
from prosky.neat.config import Config
from prosky.neat.mutation import mutate
from prosky.neat.population import Population

PUBLISHED = Path(__file__).resolve().parents[1] / "prosky" / "data" / "prosky-published.ini"


def evolved_genomes(config: Config, n: int, mutations: int, seed: int = 0) -> list:
    """n genomes of the engine, each mutated ``mutations`` times."""
    pop = Population(config.replace(neat={"pop_size": n}), seed=seed)
    rng = random.Random(seed)
    genomes = pop.ask()
    for g in genomes:
        for _ in range(mutations):
            mutate(g, config.genome, pop.innovation, rng)
    return genomes


def per_call_us(fn, *args, min_block_s: float = 0.15, blocks: int = 5) -> float:
    """Median over blocks of the mean time per call, in microseconds."""
    for _ in range(5):
        fn(*args)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < 0.05:
        fn(*args)
        n += 1
    n = max(1, int(n * min_block_s / 0.05))
    times = []
    for _ in range(blocks):
        t0 = time.perf_counter()
        for _ in range(n):
            fn(*args)
        times.append((time.perf_counter() - t0) / n * 1e6)
    return statistics.median(times)


def main() -> None:
    """Run the benchmark and write the table and JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/bench_forward.json", help="JSON output path")
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 500, 5000], help="population sizes P")
    ap.add_argument("--envs", type=int, default=1, help="envs per genome E")
    ap.add_argument("--mutations", type=int, default=50, help="mutations applied to each base genome")
    args = ap.parse_args()
    config = Config.from_ini(PUBLISHED)
    base = evolved_genomes(config, 50, args.mutations)
    rows = []
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    load_module = PopulationModule(base, config)
    load_ms = per_call_us(load_module.load, base, min_block_s=0.3, blocks=3) / 1e3
    for P in args.sizes:
        genomes = [base[i % len(base)] for i in range(P)]
        module = PopulationModule(genomes, config)
        params, spec = module.params(), module.spec
        obs = torch.rand(P, args.envs, config.genome.num_inputs)  # [P, E, n_in]
        compiled = torch.compile(population_forward, fullgraph=True, dynamic=False)
        with torch.no_grad():
            tc = time.perf_counter()
            compiled(obs, params, spec)
            compile_s = time.perf_counter() - tc
            torch.testing.assert_close(compiled(obs, params, spec), population_forward(obs, params, spec))
            for threads in (1, 2):
                torch.set_num_threads(threads)
                row = {"P": P, "E": args.envs, "threads": threads, **module.capacities,
                       "eager_us": per_call_us(population_forward, obs, params, spec),
                       "compiled_us": per_call_us(compiled, obs, params, spec), "compile_s": compile_s}
                rows.append(row)
            torch.set_num_threads(1)
    total_s = time.perf_counter() - t0
    print(f"population forward per call, published config (sum, identity/relu), E = {args.envs}, "
          f"torch {torch.__version__}, {platform.processor() or platform.machine()}")
    load_avg = os.getloadavg()[0]
    print(f"load(50 genomes) into existing buffers: {load_ms:.2f} ms; 1-min load average {load_avg:.1f} "
          f"on {os.cpu_count()} cores (timings are only meaningful on an idle machine)")
    print("| P | threads | nodes | depth | eager us | torch.compile us |")
    print("|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['P']} | {r['threads']} | {r['nodes']} | {r['depth']} | {r['eager_us']:.1f} "
              f"| {r['compiled_us']:.1f} |")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"rows": rows, "load_50_ms": load_ms, "torch": torch.__version__,
                               "load_average": load_avg, "wall_s": total_s}, indent=2))
    print(f"wrote {out} ({total_s:.0f} s)")


if __name__ == "__main__":
    main()
