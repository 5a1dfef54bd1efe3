"""Experiment: an R_min curriculum for the published experiment (does it leave the hover plateau?).

    python benchmarks/exp_rmin_curriculum.py 0:200,2:1000 [--seeds 10]
    python benchmarks/exp_rmin_curriculum.py 0:200,0.5:300,1:400,1.5:500,2:1000

The schedule is R:G pairs: train at R_min = R until generation G (counted from the start), then go on
with the next R. The populations (published config, pop 50, seeds 0..K-1 evolving together, table
engine) carry over; at each switch every population forgets its best genome and every species its
fitness history (the reward scale changes with R_min, so old fitnesses would block both the champion
and stagnation's improvement test). After each stage the champions (best genome of that stage) run
one greedy episode at that stage's R_min; prints one JSON line a stage: mean, std, the seeds' rates
in Gbit/s and the episode bound. Not a library feature: a question about the search, answered in
benchmarks/MEASUREMENTS.md (ProSky on the published experiment) and the README's Results.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch

from prosky.baselines.oracle import episode_bound_gbps
from prosky.neat import CompleteExtinctionException
from prosky.sim import presets
from prosky.train.neat_trainer import NeatTrainer, neat_config_for
from prosky.train.run_neat import champion_episode


def parse_schedule(text: str) -> list[tuple[float, int]]:
    """'0:200,2:1000' -> [(0.0, 200), (2.0, 1000)], generations strictly increasing."""
    try:
        stages = [(float(r), int(g)) for r, g in (part.split(":") for part in text.split(","))]
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"schedule: expected R:G[,R:G...], got {text!r}") from e
    gens = [g for _, g in stages]
    if gens[0] < 1 or any(b <= a for a, b in zip(gens, gens[1:], strict=False)):
        raise argparse.ArgumentTypeError(f"schedule: generations must increase from >= 1, got {gens}")
    return stages


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("schedule", type=parse_schedule)
    ap.add_argument("--seeds", type=int, default=10)
    args = ap.parse_args()
    if args.seeds < 1:
        ap.error("--seeds must be >= 1")
    torch.set_num_threads(1)
    seeds = list(range(args.seeds))
    t0 = time.perf_counter()
    populations = None
    for rmin, until in args.schedule:
        scn = presets.reference_code(rmin=rmin)
        config = neat_config_for(scn)
        trainer = NeatTrainer(scn, config, seeds, compile=True)
        if populations is not None:
            for pop in populations:
                pop.best_genome = None
                for s in pop.species.species.values():
                    s.fitness_history = []
                    s.last_improved = pop.generation
            trainer.populations = populations
        try:
            trainer.run(until)
        except CompleteExtinctionException:
            pass  # every population stopped: refused below
        if trainer.extinct:  # a stopped population's last generation stays with its trainer
            raise SystemExit(f"exp_rmin_curriculum: {trainer.extinction_summary()}; every stage needs "
                             f"every population running (a schedule within max_stagnation)")
        populations = trainer.populations
        rates = [champion_episode(g, config, scn, "cpu")["sum_rate_gbps"] for g in trainer.champions()]
        row = {"rmin": rmin, "gen": until, "mean": statistics.fmean(rates), "std": statistics.pstdev(rates),
               "rates": [round(x, 2) for x in rates], "bound": episode_bound_gbps(scn),
               "s": round(time.perf_counter() - t0)}
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
