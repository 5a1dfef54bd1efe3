"""Compiled CPU evaluation of a large population in blocks of genomes against one batch of all of them.

    python benchmarks/bench_eval_block.py [--pop 5000] [--blocks 0 250 500 1000 2000] [--rounds 3]
        [--threads 1] [--processes 1]

The published experiment's episode (presets.reference_code(), 300 steps, one env per genome) for
--pop genomes of the published config's first generation (full_direct: 352 connection genes each),
evaluated by `PopulationEvaluator(compile=True, block=B)` for each B (0: all genomes in one batch),
side by side in one process: one warm-up evaluation each (the torch.compile), then --rounds rounds
that time every evaluator once, in rotating order. --processes splits the blocks between that many
processes (1, the default: the block size alone is measured). Prints ms and us per genome (min and median over
the rounds) and checks that every block size gives the one-batch fitness (rtol 1e-5).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import torch

from prosky.cli import int_at_least
from prosky.neat.tables import TablePopulation
from prosky.sim import UavNomaEnv, presets
from prosky.train.evaluator import PopulationEvaluator
from prosky.train.neat_trainer import neat_config_for

# This measures the compiled evaluation's blocks through torch.compile, as its earlier
# readings did: no episode packages (prosky.train.episode_cache), nor builders at its exit or its
# workers'.
os.environ["PROSKY_EPISODE_CACHE"] = "0"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pop", type=int_at_least(2), default=5000,
                    help="genomes; at least 2 (the published config's elitism)")
    ap.add_argument("--blocks", type=int, nargs="+", default=[0, 250, 500, 1000, 2000])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--processes", type=int, default=1, help="PopulationEvaluator(processes=)")
    args = ap.parse_args(argv)
    if args.pop < 1 or args.rounds < 1 or any(b < 0 for b in args.blocks):
        ap.error("--pop and --rounds must be >= 1, --blocks >= 0")
    torch.set_num_threads(args.threads)
    scn = presets.reference_code()
    cfg = neat_config_for(scn, pop_size=args.pop)
    genomes = TablePopulation(cfg, seed=0).ask()
    env = UavNomaEnv(scn, num_envs=args.pop)
    evaluators, warm = {}, {}
    for b in args.blocks:
        ev = PopulationEvaluator(env, cfg, args.pop, compile=True, block=b or args.pop,
                                 processes=args.processes)
        t0 = time.perf_counter()
        fitness, _ = ev.evaluate(genomes)
        warm[b] = time.perf_counter() - t0
        evaluators[b] = (ev, fitness)
    ref = evaluators[args.blocks[0]][1]
    for b, (_, fitness) in evaluators.items():
        torch.testing.assert_close(fitness, ref, rtol=1e-5, atol=1e-4, msg=f"block {b} changed the fitness")
    times: dict[int, list[float]] = {b: [] for b in args.blocks}
    for r in range(args.rounds):
        for b in args.blocks[r % len(args.blocks):] + args.blocks[: r % len(args.blocks)]:
            t0 = time.perf_counter()
            evaluators[b][0].evaluate(genomes)
            times[b].append(1e3 * (time.perf_counter() - t0))
    print(f"pop {args.pop}, torch threads {args.threads}, load average {os.getloadavg()[0]:.2f}; "
          f"{args.rounds} rounds; every block size gave the one-batch fitness")
    print("| block | blocks | warm-up s | eval ms (min / median) | us per genome (min) |")
    print("|---|---|---|---|---|")
    for b in args.blocks:
        ev = evaluators[b][0]
        t = times[b]
        print(f"| {b or 'all'} | {-(-args.pop // ev.block)} | {warm[b]:.1f} | {min(t):.0f} / "
              f"{statistics.median(t):.0f} | {1e3 * min(t) / args.pop:.0f} |", flush=True)


if __name__ == "__main__":
    main()
