"""Champion quality on the published experiment: K seeds x the R_min sweep, against the published
ProSky row and the oracle's episode bound.

    python benchmarks/bench_quality.py [--rmin 0 0.5 1 1.5 2 2.5] [--seeds 10] [--generations 1000]
                                       [--observation reference_code|paper] [--out runs/bench_quality.json]

For every r: `--seeds` independent populations (seeds 0..K-1) evolve together in one batched
evaluation (pop 50 each, the published config, reference_code at P_T = 20 dBm); each population's
champion (best genome ever seen) then runs one greedy episode, compiled alone, in a fresh env. Prints
mean and standard deviation of the champions' sum rate, the published ProSky value and the episode
upper bound, and writes everything as JSON. `--observation paper` trains on the scaled per-user
inputs instead of the published 11 raw numbers (physics, reward and NEAT config unchanged).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import torch

from prosky.baselines.oracle import episode_bound_gbps
from prosky.sim import presets
from prosky.train.neat_trainer import NeatTrainer, neat_config_for
from prosky.train.run_neat import champion_episode

#: Published ProSky sum rate (Gbit/s) at P_T = 20 dBm by r (reference/published.md).
PUBLISHED = {0.0: 36.75, 0.5: 36.61, 1.0: 36.18, 1.5: 36.02, 2.0: 35.15, 2.5: 33.89}


def run(r: float, seeds: int, generations: int, compile: bool, observation: str = "reference_code") -> dict:
    """Train `seeds` populations at R_min = r and evaluate their champions."""
    scn = presets.reference_code(rmin=r, observation=observation)
    config = neat_config_for(scn)
    t0 = time.perf_counter()
    trainer = NeatTrainer(scn, config, list(range(seeds)), compile=compile)
    trainer.run(generations)
    train_s = time.perf_counter() - t0
    rates = [champion_episode(g, config, scn, "cpu")["sum_rate_gbps"] for g in trainer.champions()]
    bound = episode_bound_gbps(scn)
    mean = statistics.fmean(rates)
    return {"rmin": r, "observation": observation, "seeds": seeds, "generations": generations,
            "rates": rates, "mean_gbps": mean,
            "std_gbps": statistics.pstdev(rates), "min_gbps": min(rates), "max_gbps": max(rates),
            "published_gbps": PUBLISHED.get(r), "episode_bound_gbps": bound,
            "mean_fraction_of_bound": mean / bound if bound else None, "train_s": train_s}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rmin", type=float, nargs="+", default=sorted(PUBLISHED))
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--generations", type=int, default=1000)
    ap.add_argument("--observation", choices=("reference_code", "paper"), default="reference_code")
    ap.add_argument("--no-compile", action="store_true")
    ap.add_argument("--out", default="runs/bench_quality.json")
    args = ap.parse_args()
    torch.set_num_threads(1)
    rows = []
    print("| r | mean Gbit/s | std | min | max | published | bound | mean/bound | train s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in args.rmin:
        row = run(r, args.seeds, args.generations, not args.no_compile, args.observation)
        rows.append(row)
        pub = row["published_gbps"] if row["published_gbps"] is not None else "-"
        print(f"| {r} | {row['mean_gbps']:.3f} | {row['std_gbps']:.3f} | {row['min_gbps']:.3f} | "
              f"{row['max_gbps']:.3f} | {pub} | {row['episode_bound_gbps']:.3f} | "
              f"{row['mean_fraction_of_bound']:.4f} | {row['train_s']:.0f} |", flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"rows": rows, "loadavg_end": os.getloadavg()}, indent=1))


if __name__ == "__main__":
    main()
