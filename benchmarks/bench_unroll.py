"""Steps per loop iteration, inductor's asserts, hidden capacity: the compiled CPU rollout, side by side.

    python benchmarks/bench_unroll.py [--unrolls 1 2 3 5] [--hidden 8 16] [--rounds 20] [--generations 3]
        [--out runs/bench_unroll.json]

The work: the published experiment's evaluation (presets.reference_code(), pop 50, 300 steps, one
env per genome) with `PopulationEvaluator(compile=True)`. Each variant is one trainer: `unroll` steps
per `torch.while_loop` iteration, with inductor's size/alignment/scalar asserts on (torch's default)
or off (prosky's INDUCTOR_OPTIONS), starting from 8 hidden slots; then prosky's UNROLL with each
--hidden capacity to start from (prosky's MIN_HIDDEN is 16). A first throwaway compile pays the
process's one-time warm-up; then each variant's first generation (its compile) is timed, a few
generations are run, and the variants' evaluations of their own populations are interleaved
--rounds times (min and median reported). The populations may differ slightly (each variant breeds
its own from seed 0, and float rounding can reorder fitnesses), so read the evaluation times as per
episode of similar genomes; every variant checks its fitness against the unfused eager evaluator.
Prints a markdown table; writes JSON to --out.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import torch

import prosky.train.evaluator as evaluator_mod
from prosky.sim import presets
from prosky.train.evaluator import PopulationEvaluator
from prosky.train.neat_trainer import NeatTrainer, neat_config_for

#: prosky's options (asserts off); {} is torch's defaults (asserts on).
PROSKY_OPTIONS = dict(evaluator_mod.INDUCTOR_OPTIONS)
PROSKY_HIDDEN = evaluator_mod.MIN_HIDDEN

# This measures torch.compile's episode under inductor's options:
# no episode packages (prosky.train.episode_cache), nor builder processes beside it, here or in the
# processes it starts.
os.environ["PROSKY_EPISODE_CACHE"] = "0"


def make_variant(scn, unroll: int, asserts: bool, generations: int, hidden: int) -> dict:
    """A trainer whose evaluator unrolls `unroll` steps, compiled with or without asserts, with
    `hidden` hidden slots to start from."""
    tr = NeatTrainer(scn, neat_config_for(scn), [0], compile=True, processes=1)
    tr.evaluator = PopulationEvaluator(tr.env, tr.config, tr.pop_size, compile=True, unroll=unroll,
                                       processes=1)  # one process: the episode itself is measured
    if asserts:  # torch's defaults for the asserts (the options are read when the rollout compiles)
        for key in PROSKY_OPTIONS:
            tr.evaluator.options.pop(key)
    evaluator_mod.MIN_HIDDEN = hidden  # read when the evaluator first loads genomes
    try:
        t = time.perf_counter()
        tr.step()
        compile_s = time.perf_counter() - t
        for _ in range(generations):
            tr.step()
    finally:
        evaluator_mod.MIN_HIDDEN = PROSKY_HIDDEN
    genomes = tr.populations[0].ask()
    eager = PopulationEvaluator(tr.env, tr.config, tr.pop_size, compile=False)
    diff = float((tr.evaluator.evaluate(genomes)[0] - eager.evaluate(genomes)[0]).abs().max())
    assert diff < 1e-2, f"unroll {unroll}: fused fitness differs from eager by {diff}"
    return {"unroll": tr.evaluator.unroll, "asserts": asserts, "compile_s": compile_s,
            "hidden": tr.evaluator.net.capacities["hidden"],
            "max_abs_diff_vs_eager": diff, "evaluator": tr.evaluator, "genomes": genomes, "times": []}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--unrolls", type=int, nargs="+", default=[1, 2, 3, 5])
    ap.add_argument("--hidden", type=int, nargs="+", default=[8, 16],
                    help="hidden-slot capacities to start from, each with prosky's unroll and options")
    ap.add_argument("--rounds", type=int, default=20)
    ap.add_argument("--generations", type=int, default=3)
    ap.add_argument("--out", default="runs/bench_unroll.json")
    args = ap.parse_args()
    torch.set_num_threads(1)
    scn = presets.reference_code()
    make_variant(scn, 6, True, 0, 8)  # one-time warm-up of dynamo/inductor (a variant not timed)
    variants = [make_variant(scn, 1, True, args.generations, 8)]
    variants += [make_variant(scn, u, False, args.generations, 8) for u in args.unrolls]
    variants += [make_variant(scn, evaluator_mod.UNROLL, False, args.generations, h) for h in args.hidden]
    for _ in range(args.rounds):
        for v in variants:
            t = time.perf_counter()
            v["evaluator"].evaluate(v["genomes"])
            v["times"].append(time.perf_counter() - t)
    rows = []
    print("| steps per iteration | asserts | hidden slots | compile (first generation) s | episode ms, min "
          "| median |")
    print("|---|---|---|---|---|---|")
    for v in variants:
        row = {k: v[k] for k in ("unroll", "asserts", "hidden", "compile_s", "max_abs_diff_vs_eager")}
        row["episode_ms_min"] = 1e3 * min(v["times"])
        row["episode_ms_median"] = 1e3 * statistics.median(v["times"])
        rows.append(row)
        print(f"| {row['unroll']} | {'on' if row['asserts'] else 'off'} | {row['hidden']} | "
              f"{row['compile_s']:.1f} | {row['episode_ms_min']:.1f} | {row['episode_ms_median']:.1f} |")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(out.suffix + ".tmp")
    tmp.write_text(json.dumps({"machine": platform.processor() or platform.machine(),
                               "torch": torch.__version__, "rounds": args.rounds, "rows": rows}, indent=2))
    tmp.replace(out)


if __name__ == "__main__":
    main()
