"""Compiled evaluation in 1 process against 2 (a forked worker), over training generations, A/B.

    python benchmarks/bench_processes.py [--processes 1 2] [--rounds 3] [--generations 60] [--pop 50]

The published experiment (presets.reference_code(), 300 steps, the published config at --pop genomes,
seed 0) trained by `NeatTrainer(compile=True, processes=P)`: each run is a fresh Python process that
trains one warm-up generation (the compile), then --generations timed generations, split into
`trainer.evaluator.evaluate` and the rest of `step()`. The --processes settings alternate, round by
round, so a change of machine load hits each; every run also digests the fitnesses, which must agree
across settings (the worker computes the same numbers). Prints medians per run and over runs, and the
ratio of each setting's median evaluation to the first setting's.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

from prosky.cli import int_at_least

WORKER = r"""
import hashlib, json, os, statistics, sys, time
import torch
torch.set_num_threads(1)
from prosky.sim import presets
from prosky.train.neat_trainer import NeatTrainer, neat_config_for

# This measures the compiled evaluation in processes through torch.compile, as its earlier
# readings did: no episode packages (prosky.train.episode_cache), nor builders at its exit or its
# workers'.
os.environ["PROSKY_EPISODE_CACHE"] = "0"
processes, generations, pop = (int(a) for a in sys.argv[1:4])
scn = presets.reference_code()
tr = NeatTrainer(scn, neat_config_for(scn, pop_size=pop), [0], compile=True, processes=processes)
ev, orig, evals = tr.evaluator, tr.evaluator.evaluate, []
digest = hashlib.sha256()

def timed(genomes):
    t = time.perf_counter()
    out = orig(genomes)
    evals.append(time.perf_counter() - t)
    digest.update(out[0].numpy().tobytes())
    return out

ev.evaluate = timed
tr.step()
evals.clear()
steps = []
for _ in range(generations):
    t = time.perf_counter()
    tr.step()
    steps.append(time.perf_counter() - t)
print(json.dumps({"processes": ev.processes, "eval_ms": 1e3 * statistics.median(evals),
                  "generation_ms": 1e3 * statistics.median(steps), "fitness_digest": digest.hexdigest()}))
"""


def run(processes: int, generations: int, pop: int) -> dict:
    env = dict(os.environ, OMP_NUM_THREADS="1")
    res = subprocess.run([sys.executable, "-c", WORKER, str(processes), str(generations), str(pop)],
                         env=env, capture_output=True, text=True)
    if res.returncode:  # the worker's own error, not only its exit status
        sys.exit(f"bench_processes: the run with {processes} process(es) failed (exit {res.returncode}):\n"
                 f"{res.stderr[-3000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--processes", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--generations", type=int, default=60, help="timed generations after the warm-up")
    ap.add_argument("--pop", type=int_at_least(2), default=50,
                    help="genomes; at least 2 (the published config's elitism)")
    args = ap.parse_args(argv)
    if args.rounds < 1 or args.generations < 1 or min(args.processes) < 1:
        ap.error("--rounds, --generations and --processes must be >= 1")
    print(f"load average at start {os.getloadavg()[0]:.2f}; pop {args.pop}; {args.generations} generations "
          f"a run; {args.rounds} rounds")
    runs: dict[int, list[dict]] = {p: [] for p in args.processes}
    for _ in range(args.rounds):
        for p in args.processes:
            runs[p].append(run(p, args.generations, args.pop))
    digests = {r["fitness_digest"] for rs in runs.values() for r in rs}
    if len(digests) != 1:
        sys.exit("the settings gave different fitnesses")
    print("every run gave the same fitnesses")
    base = statistics.median(r["eval_ms"] for r in runs[args.processes[0]])
    print("| processes | evaluation ms (median of each run) | generation ms (median of each run) | "
          f"evaluation / {args.processes[0]} process(es) |")
    print("|---|---|---|---|")
    for p, rs in runs.items():
        ev = statistics.median(r["eval_ms"] for r in rs)
        evals = " / ".join(f"{r['eval_ms']:.2f}" for r in rs)
        gens = " / ".join(f"{r['generation_ms']:.2f}" for r in rs)
        print(f"| {p} | {evals} | {gens} | {ev / base:.3f} |")
    print(f"load average at end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
