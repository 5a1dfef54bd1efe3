"""Per-generation cost of our NEAT trainer against population size, compiled and eager, with a plot.

    python benchmarks/bench_scale.py [--settings 50,500,5000,10x50] [--modes compile,eager]
        [--engines tables,objects]
        [--compile-max 500] [--generations 5] [--generations-large 2] [--large 5000]
        [--warmup 1] [--warmup-large 2] [--threads 1]
        [--processes 0] [--malloc keep|default] [--block 0]
        [--out-dir runs/bench_scale/]

The published experiment's work per generation (presets.reference_code(), 300 steps, one env per
genome) at pop 50, 500 and 5,000 in one population, and 10 seeds x 50 (ten independent populations in
one batched env, `NeatTrainer(..., seeds=range(10))`). Each setting: construction, --warmup warm-up
generations (torch.compile happens in the first; --warmup-large at --large genomes and more, where the
heap still grows in the second: 36,449 page faults in it at 5,000, 852 in the third, then none, in
benchmarks/MEASUREMENTS.md), then --generations timed generations (--generations-large
for settings of at least --large genomes, where the Python NEAT tell is slow), split into
`trainer.evaluator.evaluate` and the rest of `step()` (ask, tell, metrics). compile=True is timed only
for settings of at most --compile-max genomes (pop 50, 500 and 10 x 50 by default). The cost should grow
sub-linearly in the genome count until the CPU is saturated: the per-genome column shows it. The
evaluation's "load" column is the part of it this process spends planning the genomes and writing them
into the padded tensors, before any episode runs.
--engines picks the NEAT engines (default tables; tables,objects times both, row by row). --processes
is the compiled evaluation's (0: the library's default, 2 from 100 genomes on a 2-core CPU with 1 torch
thread, else 1). --malloc keep (the default) applies `prosky.train.allocator.keep_freed_memory()` first,
as `prosky train neat` does; default leaves glibc's allocator as it is. --block sets the most genomes
of one compiled CPU rollout (`prosky.train.evaluator.BLOCK`; 0: the library's value), for A/B runs.
Writes bench_scale.json, bench_scale.md and bench_scale.png (log-log: ms per generation and us per
genome against genomes per generation) to --out-dir.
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

import prosky.train.evaluator as evaluator_module
from prosky.sim import presets
from prosky.train.allocator import keep_freed_memory
from prosky.train.neat_trainer import ENGINES, NeatTrainer, neat_config_for

# This measures generations against population size through torch.compile, as its earlier
# readings did: no episode packages (prosky.train.episode_cache), nor builders at its exit or its
# workers'.
os.environ["PROSKY_EPISODE_CACHE"] = "0"


def graphs_compiled() -> int:
    """torch._dynamo's count of graphs compiled so far in this process (a private counter; 0 if gone)."""
    try:
        from torch._dynamo.utils import counters
    except ImportError:
        return 0
    return int(counters["stats"]["unique_graphs"])


def parse_setting(text: str) -> tuple[int, int]:
    """'500' -> (1 seed, pop 500); '10x50' -> (10 seeds, pop 50)."""
    if "x" in text:
        k, p = text.split("x")
        return int(k), int(p)
    return 1, int(text)


def bench_one(seeds: int, pop: int, compile: bool, generations: int, engine: str = "tables",
              processes: int = 0, warmup: int = 1) -> dict:
    """Construction, `warmup` warm-up generations and `generations` timed generations of one trainer."""
    scn = presets.reference_code()
    t0 = time.perf_counter()
    tr = NeatTrainer(scn, neat_config_for(scn, pop_size=pop), list(range(seeds)), compile=compile,
                     engine=engine, processes=(processes or None) if compile else None)
    init_s = time.perf_counter() - t0
    evals: list[float] = []
    ev, orig = tr.evaluator, tr.evaluator.evaluate

    def timed_evaluate(genomes):
        t = time.perf_counter()
        out = orig(genomes)
        evals.append(time.perf_counter() - t)
        return out

    ev.evaluate = timed_evaluate  # instance attribute: this trainer only
    loads: list[float] = []  # per evaluation: the genomes planned and written into the padded tensors
    orig_load = ev._load

    def timed(fn):
        def run(*args):
            t = time.perf_counter()
            out = fn(*args)
            loads.append(time.perf_counter() - t)
            return out
        return run

    ev._load = timed(orig_load)
    try:
        t0 = time.perf_counter()
        tr.step()
        warm_s, warm_eval_s = time.perf_counter() - t0, evals.pop()
        for _ in range(warmup - 1):  # the heap's growth, not the steady cost of a generation
            tr.step()
        evals.clear()
        loads.clear()
        totals, rebuilds, conns = [], 0, []
        graphs = graphs_compiled()
        for _ in range(generations):
            fused = ev.runner._fused
            t0 = time.perf_counter()
            m = tr.step()
            totals.append(time.perf_counter() - t0)
            rebuilds += int(ev.runner._fused is not fused)
            conns.append(m["neat/mean_connections"])
    finally:
        del ev._load  # the class's method again
    recompiles = graphs_compiled() - graphs
    n = seeds * pop
    total, ev_mean = statistics.fmean(totals), statistics.fmean(evals)
    med = statistics.median
    neats = [t - e for t, e in zip(totals, evals, strict=True)]
    return {"setting": f"{seeds}x{pop}" if seeds > 1 else str(pop), "seeds": seeds, "pop_size": pop,
            "genomes": n, "compile": compile, "engine": engine, "processes": ev.processes,
            "generations": generations, "warmup_generations": warmup,
            "construction_s": init_s,
            "warmup_s": warm_s, "warmup_eval_s": warm_eval_s,
            "total_ms": 1e3 * total, "total_ms_median": 1e3 * statistics.median(totals),
            "eval_ms": 1e3 * ev_mean, "neat_ms": 1e3 * (total - ev_mean),
            "load_ms": 1e3 * sum(loads) / generations,
            "eval_ms_median": 1e3 * med(evals), "neat_ms_median": 1e3 * med(neats),
            "us_per_genome_median": 1e6 * med(totals) / n,
            "us_per_genome": 1e6 * total / n, "eval_us_per_genome": 1e6 * ev_mean / n,
            "env_steps_per_s": n * scn.num_steps / ev_mean, "fused_rebuilds": rebuilds,
            "recompiles": recompiles,
            "mean_connections": statistics.fmean(conns), "total_s": totals, "eval_s": evals}


def markdown(res: dict) -> str:
    m = res["meta"]
    kept = m.get("kept_freed_memory")
    allocator = f"kept freed memory ({', '.join(kept)})" if kept else "as it was"
    lines = [f"load average (1/5/15 min): start {' / '.join(f'{v:.2f}' for v in m['loadavg_start'])}, "
             f"end {' / '.join(f'{v:.2f}' for v in m['loadavg_end'])}; {m['cpu_count']} CPUs, torch threads "
             f"{m['threads']}, torch {m['torch']}; reference_code, 300 steps, 1 env per genome; glibc "
             f"allocator: {allocator}; compiled CPU rollouts of at most {m.get('block', '?')} genomes",
             "",
             "Per generation: mean (median) over the timed generations; a fused-rollout rebuild (a new "
             "torch.compile) lands in the mean, not in the median. env-steps/s: of the mean evaluation. "
             "load: of the evaluation, the mean time this process spent planning the genomes and "
             "writing them into the padded tensors (before any episode; with 2 processes the worker "
             "waits for it).", "",
             "| setting | genomes | engine | mode | gens | first gen s | eval ms/gen | of which load | "
             "NEAT ms/gen | "
             "total ms/gen | us/genome | eval us/genome | env-steps/s | recompiles (spec rebuilds) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        rc = f"{r['recompiles']} ({r['fused_rebuilds']})" if r["compile"] else "-"
        lines.append(f"| {r['setting']} | {r['genomes']} | {r.get('engine', 'objects')} | "
                     f"{'compile' if r['compile'] else 'eager'} | "
                     f"{r['generations']} | {r['warmup_s']:.2f} | "
                     f"{r['eval_ms']:.1f} ({r['eval_ms_median']:.1f}) | "
                     f"{r['load_ms']:.1f} | "
                     f"{r['neat_ms']:.1f} ({r['neat_ms_median']:.1f}) | "
                     f"{r['total_ms']:.1f} ({r['total_ms_median']:.1f}) | "
                     f"{r['us_per_genome']:.0f} ({r['us_per_genome_median']:.0f}) | "
                     f"{r['eval_us_per_genome']:.0f} | "
                     f"{r['env_steps_per_s']:.3g} | "
                     f"{rc} |")
    return "\n".join(lines)


def plot(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    kinds = sorted({(r.get("engine", "objects"), r["compile"]) for r in res["rows"]}, reverse=True)
    for i, (engine, compile) in enumerate(kinds):
        color = f"C{i}"
        mode = f"{engine}, {'compile' if compile else 'eager'}"
        mine = [r for r in res["rows"] if r["compile"] == compile and r.get("engine", "objects") == engine]
        rows = sorted((r for r in mine if r["seeds"] == 1), key=lambda r: r["genomes"])
        multi = [r for r in mine if r["seeds"] > 1]
        if rows:
            x = [r["genomes"] for r in rows]
            a1.plot(x, [r["total_ms_median"] for r in rows], "o-", color=color, label=f"{mode}: total")
            a1.plot(x, [r["eval_ms_median"] for r in rows], "s--", color=color, alpha=0.7,
                    label=f"{mode}: eval")
            a1.plot(x, [r["neat_ms_median"] for r in rows], "^:", color=color, alpha=0.7,
                    label=f"{mode}: NEAT")
            a2.plot(x, [r["us_per_genome_median"] for r in rows], "o-", color=color, label=f"{mode}: total")
            a2.plot(x, [1e3 * r["eval_ms_median"] / r["genomes"] for r in rows], "s--", color=color,
                    alpha=0.7, label=f"{mode}: eval")
            x0, y0 = rows[0]["genomes"], rows[0]["total_ms_median"]
            a1.plot([x0, x[-1]], [y0, y0 * x[-1] / x0], color=color, lw=0.6, alpha=0.4)  # linear growth
        for r in multi:
            a1.plot([r["genomes"]], [r["total_ms_median"]], "*", ms=12, color=color,
                    label=f"{mode}: {r['seeds']} seeds x {r['pop_size']}")
            a2.plot([r["genomes"]], [r["us_per_genome_median"]], "*", ms=12, color=color)
    for ax, title, ylab in ((a1, "per generation (thin: linear in genomes)", "ms per generation"),
                            (a2, "per genome", "us per genome per generation")):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("genomes per generation")
        ax.set_ylabel(ylab)
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
    a1.legend(fontsize=7)
    a2.legend(fontsize=7)
    fig.suptitle(f"ProSky NEAT trainer, reference_code, 300 steps, {res['meta']['threads']} torch thread(s); "
                 "median over the timed generations")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--settings", default="50,500,5000,10x50", help="pop sizes; KxP = K seeds of pop P")
    ap.add_argument("--modes", default="compile,eager")
    ap.add_argument("--compile-max", type=int, default=500, help="compile only up to this many genomes")
    ap.add_argument("--generations", type=int, default=5, help="timed generations after the warm-up")
    ap.add_argument("--generations-large", type=int, default=2)
    ap.add_argument("--large", type=int, default=5000,
                    help="genomes from which --generations-large and --warmup-large hold")
    ap.add_argument("--warmup", type=int, default=1, help="untimed generations first (compile included)")
    ap.add_argument("--warmup-large", type=int, default=2)
    ap.add_argument("--engines", default="tables", help="NEAT engines, comma-separated: tables, objects")
    ap.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    ap.add_argument("--processes", type=int, default=0, help="compiled evaluation's processes (0: default)")
    ap.add_argument("--malloc", choices=("keep", "default"), default="keep",
                    help="keep: glibc keeps freed memory, as `prosky train neat` sets it; default: as it is")
    ap.add_argument("--block", type=int, default=0,
                    help="most genomes of one compiled CPU rollout (0: the library's BLOCK)")
    ap.add_argument("--out-dir", default="runs/bench_scale/")
    args = ap.parse_args(argv)
    if args.block < 0:
        ap.error(f"argument --block: must be >= 0, got {args.block}")
    for name in ("generations", "generations_large", "warmup", "warmup_large"):
        if getattr(args, name) < 1:
            ap.error(f"argument --{name.replace('_', '-')}: must be >= 1, got {getattr(args, name)}")
    if args.block:
        evaluator_module.BLOCK = args.block
    kept = keep_freed_memory() if args.malloc == "keep" else []

    torch.set_num_threads(args.threads)
    load_start = os.getloadavg()
    t_start = time.perf_counter()
    rows = []
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    engines = [e.strip() for e in args.engines.split(",") if e.strip()]
    for e in engines:
        if e not in ENGINES:
            ap.error(f"argument --engines: {e!r} is not one of {', '.join(ENGINES)}")
    for text in (s.strip() for s in args.settings.split(",") if s.strip()):
        seeds, pop = parse_setting(text)
        n = seeds * pop
        gens = args.generations_large if n >= args.large else args.generations
        warmup = args.warmup_large if n >= args.large else args.warmup
        for engine, mode in ((e, m) for e in engines for m in modes):
            if mode == "compile" and n > args.compile_max:
                continue
            r = bench_one(seeds, pop, mode == "compile", gens, engine, args.processes, warmup)
            rows.append(r)
            print(f"{r['setting']:>6} {engine:>7} {mode:>7}: first generation {r['warmup_s']:.2f} s, "
                  f"eval {r['eval_ms']:.1f} ms, "
                  f"NEAT {r['neat_ms']:.1f} ms, total {r['total_ms']:.1f} ms per generation", flush=True)
    res = {"meta": {"torch": torch.__version__, "python": platform.python_version(),
                    "cpu_count": os.cpu_count(), "threads": args.threads, "platform": platform.platform(),
                    "loadavg_start": load_start, "loadavg_end": os.getloadavg(), "kept_freed_memory": kept,
                    "block": evaluator_module.BLOCK,
                    "bench_wall_s": time.perf_counter() - t_start}, "rows": rows}
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    md = markdown(res)
    print()
    print(md)
    (out / "bench_scale.json").write_text(json.dumps(res, indent=1))
    (out / "bench_scale.md").write_text(md + "\n")
    plot(res, out / "bench_scale.png")
    print(f"\nwrote {out / 'bench_scale.json'}, {out / 'bench_scale.md'}, {out / 'bench_scale.png'}")


if __name__ == "__main__":
    main()
