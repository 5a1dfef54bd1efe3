"""The first compiled generation in a fresh process: torch.compile of the fused episode, cold and warm.

    python benchmarks/bench_first_generation.py [--runs 2] [--modes loop:3 loop:3:-cpp_wrapper chunk:10
        loop:1@2] [--pop 50]

Each run is a new Python process that builds a `PopulationEvaluator(compile=True)` for the published
experiment (presets.reference_code(), pop --pop, the published config's first generation) and times
its first `evaluate` (dynamo, inductor and the C++ compiler), then the best of 10 more (the episode).
A mode is `loop:U` (the episode as one `torch.while_loop` of U steps per iteration) or `chunk:C` (C
unrolled steps per compiled call, num_steps / C calls); a third part `:-KEY[-KEY...]` leaves those of
prosky's CPU inductor options (`CPU_OPTIONS` and `LOOP_OPTIONS` in prosky/train/evaluator.py) out, e.g.
`:-cpp_wrapper` for inductor's generated Python wrapper, or `:-unsafe_marked_cacheable_functions` for a
loop the FX graph cache skips (a warm process then traces and lowers it again); a suffix `@P`
evaluates in P processes (`processes=P`: the forked workers compile their own copy of the episode at
the same time; without it, 1 process, so the episode itself is timed). "cold" runs get an empty
TORCHINDUCTOR_CACHE_DIR, as on a machine that never ran ProSky; "warm" runs share one cache directory
per mode that a first, untimed process filled. Every round runs each mode cold, then warm. Prints
process start-up (imports included), the first evaluation of each run, the episode, inductor's own
phase times for the C++ compile (compile_file, async_compile.wait), and a 1000-generation estimate of
evaluation time (first evaluation + 999 episodes), and checks that every mode gives the same fitness.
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

from prosky.cli import int_at_least
from prosky.train.evaluator import CPU_OPTIONS, LOOP_OPTIONS

DROPPABLE = {**CPU_OPTIONS, **LOOP_OPTIONS}  # the options a mode may leave out

# This measures torch.compile's first generation:
# no episode packages (prosky.train.episode_cache), nor builder processes beside it, here or in the
# processes it starts.
os.environ["PROSKY_EPISODE_CACHE"] = "0"

WORKER = r"""
import json, sys, time
t_start = time.perf_counter()
import torch
torch.set_num_threads(1)
from prosky.neat.tables import TablePopulation
from prosky.sim import UavNomaEnv, presets
from prosky.train.evaluator import PopulationEvaluator
from prosky.train.neat_trainer import neat_config_for
pop, (mode, processes) = int(sys.argv[1]), (sys.argv[2].split("@") + ["1"])[:2]
kind, n, *without = mode.split(":")
scn = presets.reference_code()
cfg = neat_config_for(scn, pop_size=pop)
genomes = TablePopulation(cfg, seed=0).ask()
how = {"unroll": int(n)} if kind == "loop" else {"episode_loop": False, "chunk": int(n)}
ev = PopulationEvaluator(UavNomaEnv(scn, num_envs=pop), cfg, pop, compile=True, processes=int(processes),
                         **how)
for key in "".join(without).split("-"):
    ev.options.pop(key, None)
t0 = time.perf_counter()
fitness, _ = ev.evaluate(genomes)
t1 = time.perf_counter()
episodes = []
for _ in range(10):
    a = time.perf_counter()
    ev.evaluate(genomes)
    episodes.append(time.perf_counter() - a)
from torch._dynamo.utils import compile_times
phases = {}
for line in compile_times(repr="str", aggregate=True).splitlines():
    name, _, value = line.rpartition(",")
    try:
        phases[name.strip()] = float(value)
    except ValueError:
        pass
print(json.dumps({"startup_s": t0 - t_start, "first_s": t1 - t0, "episode_ms": 1e3 * min(episodes),
                  "fitness": fitness.tolist(),
                  "compile_file_s": phases.get("compile_file"),
                  "async_wait_s": phases.get("async_compile.wait")}))
"""


def run(pop: int, mode: str, cache: str) -> dict:
    env = dict(os.environ, TORCHINDUCTOR_CACHE_DIR=cache, OMP_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", WORKER, str(pop), mode], env=env, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=2, help="cold and warm runs each")
    ap.add_argument("--modes", nargs="+", default=["loop:3", "chunk:10"])
    ap.add_argument("--pop", type=int_at_least(2), default=50,
                    help="genomes; at least 2 (the published config's elitism)")
    args = ap.parse_args(argv)
    for m in args.modes:
        base, *procs = m.split("@")
        kind, n, *without = base.split(":")
        dropped = "".join(without).split("-")
        bad = len(without) > 1 or (without and (dropped[0] or not set(dropped[1:]) <= set(DROPPABLE)))
        bad = bad or (kind == "chunk" and bool(set(dropped[1:]) & set(LOOP_OPTIONS)))  # loop modes only
        bad = bad or len(procs) > 1 or (procs and not (procs[0].isdigit() and int(procs[0]) >= 1))
        if kind not in ("loop", "chunk") or not n.isdigit() or int(n) < 1 or bad:
            ap.error(f"--modes: expected loop:U or chunk:C with a positive integer, then optionally "
                     f":-KEY[-KEY...] with KEY among {', '.join(DROPPABLE)} (the last for loop modes "
                     f"only), then optionally @P (processes "
                     f">= 1), got {m!r}")
    if args.runs < 1 or args.pop < 1:
        ap.error("--runs and --pop must be >= 1")
    print(f"load average at start {os.getloadavg()[0]:.2f}; pop {args.pop}; {args.runs} runs each")
    warm_dirs = {m: tempfile.mkdtemp(prefix="inductor_warm_") for m in args.modes}
    rows: dict[tuple[str, str], list[dict]] = {}
    for m in args.modes:
        run(args.pop, m, warm_dirs[m])  # fills the mode's shared cache
    for _ in range(args.runs):
        for m in args.modes:
            cold_dir = tempfile.mkdtemp(prefix="inductor_cold_")
            rows.setdefault((m, "cold"), []).append(run(args.pop, m, cold_dir))
            shutil.rmtree(cold_dir, ignore_errors=True)
            rows.setdefault((m, "warm"), []).append(run(args.pop, m, warm_dirs[m]))
    for folder in warm_dirs.values():
        shutil.rmtree(folder, ignore_errors=True)
    ref = rows[(args.modes[0], "cold")][0]["fitness"]
    for rs in rows.values():
        for r in rs:
            if max(abs(a - b) / max(1.0, abs(b)) for a, b in zip(r["fitness"], ref, strict=True)) > 1e-5:
                sys.exit("the modes gave different fitness")
    print("every mode gave the same fitness (rtol 1e-5)")
    print("| mode | cache | start-up s | first evaluation s (each run) | episode ms (median) | "
          "C++ compile_file s | async_compile.wait s | 1000 generations' evaluation s |")
    print("|---|---|---|---|---|---|---|---|")
    for (m, kind), rs in rows.items():
        def med(key: str, rs=rs) -> float | None:
            vals = [r[key] for r in rs if r[key] is not None]
            return statistics.median(vals) if vals else None

        first, episode = med("first_s"), med("episode_ms")
        fmt = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
        each = " / ".join(f"{r['first_s']:.1f}" for r in rs)
        print(f"| {m} | {kind} | {fmt(med('startup_s'))} | {each} | "
              f"{fmt(episode)} | {fmt(med('compile_file_s'))} | {fmt(med('async_wait_s'))} | "
              f"{first + 999 * episode / 1e3:.1f} |", flush=True)


if __name__ == "__main__":
    main()
