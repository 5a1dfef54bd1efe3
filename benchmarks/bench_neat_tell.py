"""The table engine's NEAT generation (``ask`` + ``tell``) against population size, optionally A/B
against another git revision of the whole package.

    python benchmarks/bench_neat_tell.py [--sizes 50 500 5000] [--generations 6] [--rounds 2]
        [--seed 0] [--compatibility-threshold T] [--baseline-ref REF]

For each size, a ``TablePopulation`` on the published config (pop_size set to the size) is told
seeded random fitnesses for --generations generations after two untimed ones; the table gives the
median milliseconds of a generation and of a generation per genome, and the table's width (the
connection keys, the distinct connection genes the population holds) and species at the end.
--compatibility-threshold replaces the published 3.0 (which keeps one species under random fitness)
to breed many species. With --baseline-ref, REF's tree is
exported to a temporary directory and the same work runs there; each round runs both trees in
fresh processes, in alternating order, and the ratio is REF's median over this tree's. Both trees
must breed the same genomes (a digest of the last generation's genes is compared), so a speed-up
that changes what NEAT does is refused.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

WORKER = r"""
import hashlib, json, sys, time
import numpy as np
from prosky.neat import Config
from prosky.neat.tables import TablePopulation
ini, pop, gens, seed, thr = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
cfg = Config.from_ini(ini).replace(neat={"pop_size": pop})
if thr != "-":
    cfg = cfg.replace(species_set={"compatibility_threshold": float(thr)})
tp = TablePopulation(cfg, seed=seed)
rng = np.random.default_rng(seed)
times = []
for g in range(gens + 2):
    t0 = time.perf_counter()
    tp.ask()
    tp.tell(rng.random(pop).tolist())
    if g >= 2:
        times.append(1e3 * (time.perf_counter() - t0))
h = hashlib.sha256()
for g in tp.genomes():
    nodes = sorted((k, n.bias, n.response, n.activation, n.aggregation, n.time_constant)
                   for k, n in g.nodes.items())
    conns = sorted((k, c.weight, c.enabled, c.innovation) for k, c in g.connections.items())
    h.update(repr((g.key, nodes, conns)).encode())
for sid, s in sorted(tp.species.species.items()):
    h.update(repr((sid, sorted(s.members))).encode())
print(json.dumps({"ms": times, "K": int(tp.table.K), "species": len(tp.species.species),
                  "digest": h.hexdigest()}))
"""


def export(ref: str) -> Path:
    """REF's tracked files in a new temporary directory."""
    out = Path(tempfile.mkdtemp(prefix="bench_neat_tell_"))
    archive = subprocess.run(["git", "archive", ref], cwd=ROOT, check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(out)], input=archive, check=True)
    return out


def run_worker(tree: Path, pop: int, generations: int, seed: int, threshold: float | None) -> dict:
    """One fresh process importing prosky from ``tree``."""
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1")
    ini = tree / "prosky" / "data" / "prosky-published.ini"
    thr = "-" if threshold is None else repr(threshold)
    res = subprocess.run([sys.executable, "-c", WORKER, str(ini), str(pop), str(generations), str(seed), thr],
                         cwd=tree, env=env, check=True, capture_output=True, text=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 500, 5000])
    ap.add_argument("--generations", type=int, default=6)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--compatibility-threshold", type=float, default=None)
    ap.add_argument("--baseline-ref", default=None)
    args = ap.parse_args(argv)
    if args.generations < 1 or args.rounds < 1:
        ap.error("--generations and --rounds must be at least 1")
    trees = {"this tree": ROOT}
    if args.baseline_ref:
        trees[args.baseline_ref] = export(args.baseline_ref)
    try:
        compare(trees, args)
    finally:
        if args.baseline_ref:
            shutil.rmtree(trees[args.baseline_ref], ignore_errors=True)


def compare(trees: dict[str, Path], args: argparse.Namespace) -> None:
    """The table: every size, both trees, alternating rounds."""
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    print(f"load average at start {os.getloadavg()[0]:.2f}; this tree's HEAD {head.stdout.strip()}; "
          f"{args.generations} timed generations x {args.rounds} rounds per tree")
    cols = " | ".join(f"{n}: ms / gen (median) | us / genome" for n in trees)
    print(f"| pop | connection keys | species | {cols} |"
          + (" baseline / this tree |" if len(trees) > 1 else ""))
    print("|---" * (3 + 2 * len(trees) + (len(trees) > 1)) + "|")
    for pop in args.sizes:
        times: dict[str, list[float]] = {name: [] for name in trees}
        seen: dict[str, dict] = {}
        for r in range(args.rounds):
            for name in list(trees)[:: 1 if r % 2 == 0 else -1]:
                seen[name] = run_worker(trees[name], pop, args.generations, args.seed,
                                        args.compatibility_threshold)
                times[name] += seen[name]["ms"]
        digests = {seen[n]["digest"] for n in trees}
        if len(digests) != 1:
            sys.exit(f"pop {pop}: the trees bred different genomes; not a like-for-like comparison")
        med = {n: statistics.median(times[n]) for n in trees}
        row = f"| {pop} | {seen['this tree']['K']} | {seen['this tree']['species']} | " + " | ".join(
            f"{med[n]:.1f} | {1e3 * med[n] / pop:.0f}" for n in trees)
        if len(trees) > 1:
            row += f" | {med[args.baseline_ref] / med['this tree']:.2f}x"
        print(row + " |", flush=True)


if __name__ == "__main__":
    main()
