"""The speed bar: the published experiment with our batched trainer against neat-python's own loop.

    python benchmarks/bench_neat_vs_neatpython.py [--generations 50] [--np-generations 3] [--full]
        [--full-without-package] [--engines tables objects] [--processes 0] [--threads 1]
        [--no-numpy-env] [--late-conns 0] [--target-s 15] [--seed 0]
        [--out runs/bench_neat_vs_neatpython.json]

The work: presets.reference_code() (rmin 0), pop 50, 300 steps per episode, 1000 generations.

- neat-python (optional benchmark dependency, `pip install -e .[bench]`): `neat.Population` on
  prosky/data/prosky-published.ini; per genome `neat.nn.FeedForwardNetwork.create`, then a 300-step
  episode of a scalar Python env (benchmarks/published_env.py), `activate` per step, action = argmax of
  the 32 outputs, fitness = mean reward: the way the published code ran. Two env flavours: plain floats
  (`math`, the faster and so the stricter baseline) and numpy (the published code's style). Timed over
  --np-generations generations (about 1.4 s each), split into the evaluation loop and the rest
  (reproduction + speciation), and extrapolated linearly to 1000 generations. The published config's
  deletions shrink the genomes over a run (352 connections at first; by generation 1000 in ours about a
  dozen under neat-python 2.0's crossover rule, some 260 under 0.92's, the trainer's default), so that
  overstates the loop's cost over a run of genomes our size; the loop is also timed on two copies of
  its population pruned to --late-conns connections (default, with --full: our whole run's last
  generation's mean; without --full and --late-conns, no such row), which brackets it from below.
  (neat-python 2.0's own run breeds with 2.0's rule: neither row is that run.)
- ours: `NeatTrainer(presets.reference_code(), neat_config_for(scn), [0], compile=True, engine=E)` for
  each NEAT engine E of --engines (tables: the gene-table engine, the default; objects: the reference
  object engine) and each evaluation process count of --processes (0: the library's default, 2 on a
  2-core CPU; compiled runs only), interleaved generation by generation; the first
  generation (which includes torch.compile) is timed on its own, then --generations generations split
  into `trainer.evaluator.evaluate` and the rest of `step()` (ask, tell, metrics). Also compile=False.
  --full also runs the whole 1000-generation experiment end to end (construction, importing dynamo and
  inductor, and the compile included; not the interpreter's start or torch's import), first, before anything
  else compiles: inductor's on-disk cache applies, so point TORCHINDUCTOR_CACHE_DIR at an empty folder
  for a cold compile; the row says which it was (the files in the cache folder at its start). So does
  prosky's episode cache (prosky.train.episode_cache): where it holds the episode's AOTInductor package
  the whole run loads that instead (no dynamo, no compile: the row says "episode package"); where it
  does not, the run asks for a builder at exit (this benchmark's exit); PROSKY_EPISODE_CACHE=0 leaves
  it out, and --full-without-package adds each whole run with it off, after the others.

Everything runs in one process with the neat-python and our generations interleaved, so a change of
machine load hits both. Before timing, the scalar env is checked against prosky's float64 env (an
assert on rewards, observations and per-user SEs). Prints a markdown table and the bar verdicts;
writes JSON to --out.
"""

from __future__ import annotations

import argparse
import copy
import importlib.util
import inspect
import json
import os
import platform
import random
import statistics
import sys
import time
from pathlib import Path

import torch

from prosky.sim import presets
from prosky.train import episode_cache
from prosky.train.neat_trainer import ENGINES, PUBLISHED_INI, NeatTrainer, neat_config_for

HERE = Path(__file__).resolve().parent
GENERATIONS_FULL = 1000


def graphs_compiled() -> int:
    """torch._dynamo's count of graphs compiled so far in this process (a private counter; 0 if gone)."""
    try:
        from torch._dynamo.utils import counters
    except ImportError:
        return 0
    return int(counters["stats"]["unique_graphs"])


def _published_env():
    """The benchmarks/published_env.py module (imported lazily: no sys.path change at import time)."""
    if str(HERE) not in sys.path:
        sys.path.insert(0, str(HERE))
    import published_env

    return published_env


class NeatPythonRun:
    """neat-python 2.0 evolving on the scalar env, one `Population.run(f, 1)` per timed generation."""

    def __init__(self, neat, env_kind: str, seed: int = 0) -> None:
        pe = _published_env()
        self.neat, self.kind = neat, env_kind
        self.config = neat.Config(neat.DefaultGenome, neat.DefaultReproduction, neat.DefaultSpeciesSet,
                                  neat.DefaultStagnation, str(PUBLISHED_INI))
        self.env = pe.PublishedEnv() if env_kind == "math" else pe.PublishedEnvNumpy()
        self.T = pe.NUM_STEPS
        self.pop = neat.Population(self.config, seed=seed)
        self.total_s: list[float] = []
        self.eval_s: list[float] = []
        self.connections: list[float] = []

    def evaluate(self, genomes, config) -> float:
        """The published loop over (id, genome) pairs: sets each fitness; returns the seconds taken."""
        t0 = time.perf_counter()
        create, env, T = self.neat.nn.FeedForwardNetwork.create, self.env, self.T
        if self.kind == "math":
            def argmax(out: list[float]) -> int:
                return out.index(max(out))
        else:
            import numpy as np

            argmax = np.argmax
        for _, genome in genomes:
            net = create(genome, config)
            obs = env.reset()
            total = 0.0
            for _ in range(T):
                obs, r, _, _ = env.step(int(argmax(net.activate(obs))))
                total += r
            genome.fitness = total / T
        return time.perf_counter() - t0

    def _eval_genomes(self, genomes, config) -> None:
        self.eval_s.append(self.evaluate(genomes, config))
        self.connections.append(statistics.fmean(
            sum(c.enabled for c in g.connections.values()) for _, g in genomes))

    def eval_pruned(self, conns: int, seed: int = 0) -> float:
        """Seconds of one evaluation loop over copies of the current population pruned to at most
        `conns` enabled connections per genome (random ones kept): the loop's cost late in a run,
        where the published config's deletions have shrunk the genomes."""
        rng = random.Random(seed)
        pruned = []
        for gid, g in self.pop.population.items():
            g = copy.deepcopy(g)
            keys = [k for k, c in g.connections.items() if c.enabled]
            for k in rng.sample(keys, max(len(keys) - conns, 0)):
                del g.connections[k]
            pruned.append((gid, g))
        return self.evaluate(pruned, self.config)

    def step(self) -> None:
        t0 = time.perf_counter()
        self.pop.run(self._eval_genomes, 1)
        self.total_s.append(time.perf_counter() - t0)


class OursRun:
    """Our NeatTrainer with `evaluator.evaluate` wrapped (on the instance) to time the evaluation."""

    def __init__(self, compile: bool, seed: int = 0, engine: str = "tables", processes: int = 0) -> None:
        scn = presets.reference_code()
        t0 = time.perf_counter()
        self.trainer = NeatTrainer(scn, neat_config_for(scn), [seed], compile=compile, engine=engine,
                                   processes=processes or None)
        self.engine, self.processes = engine, self.trainer.evaluator.processes
        self.init_s = time.perf_counter() - t0
        self.compile = compile
        self.total_s: list[float] = []
        self.eval_s: list[float] = []
        self.connections: list[float] = []
        self.rebuilds: list[int] = []  # 1 where the generation built a new fused (compiled) rollout
        self.compiles: list[int] = []  # graphs torch.compile compiled during the generation
        ev = self.trainer.evaluator
        orig = ev.evaluate

        def timed_evaluate(genomes):
            t = time.perf_counter()
            out = orig(genomes)
            self.eval_s.append(time.perf_counter() - t)
            return out

        ev.evaluate = timed_evaluate

    def step(self) -> None:
        fused_before = self.trainer.evaluator.runner._fused
        graphs = graphs_compiled()
        t0 = time.perf_counter()
        m = self.trainer.step()
        self.total_s.append(time.perf_counter() - t0)
        self.connections.append(m["neat/mean_connections"])
        self.rebuilds.append(int(self.trainer.evaluator.runner._fused is not fused_before))  # this process's
        self.compiles.append(graphs_compiled() - graphs)


def _summary(total: list[float], evals: list[float]) -> dict:
    return {"generations": len(total),
            "total_ms_mean": 1e3 * statistics.fmean(total), "total_ms_median": 1e3 * statistics.median(total),
            "total_ms_max": 1e3 * max(total),
            "eval_ms_mean": 1e3 * statistics.fmean(evals), "eval_ms_median": 1e3 * statistics.median(evals),
            "neat_ms_mean": 1e3 * (statistics.fmean(total) - statistics.fmean(evals)),
            "total_s": total, "eval_s": evals}


def _chunks(n: int, k: int) -> list[int]:
    """n split into k near-equal non-negative parts."""
    return [n // k + (i < n % k) for i in range(k)]


def _cache_files() -> tuple[str, int]:
    """(inductor's cache folder, how many files it holds): 0 files means the next compile is cold."""
    # the module loaded from its file: importing it as torch._inductor.runtime.cache_dir_utils would run
    # torch._inductor's __init__, which imports dynamo (some 2-3 s) before the whole run's clock starts
    path = Path(torch.__file__).parent / "_inductor" / "runtime" / "cache_dir_utils.py"
    try:
        spec = importlib.util.spec_from_file_location("_prosky_bench_cache_dir_utils", path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        d = Path(module.cache_dir())
    except (OSError, ImportError, AttributeError):  # another torch layout: unknown
        return "", -1
    return str(d), sum(1 for p in d.rglob("*") if p.is_file()) if d.is_dir() else 0


def full_run(engine: str, processes: int, seed: int) -> dict:
    """Our whole 1000-generation experiment, construction and compile included, timed end to end."""
    # A whole run before this one imported dynamo and compiled: compile again (inductor's on-disk cache
    # still applies). The first one leaves dynamo unimported, so that it pays for the import, as a
    # `prosky train neat` process does (asking for the graph count would import it too).
    dynamo_imported = "torch._dynamo" in sys.modules
    if dynamo_imported:
        torch._dynamo.reset()
    folder, files = _cache_files()
    graphs0 = graphs_compiled() if dynamo_imported else 0
    t0 = time.perf_counter()
    scn = presets.reference_code()
    tr = NeatTrainer(scn, neat_config_for(scn), [seed], compile=True, engine=engine,
                     processes=processes or None)
    tr.run(GENERATIONS_FULL)
    tr.evaluator.close()
    f = {"generations": GENERATIONS_FULL, "wall_s": time.perf_counter() - t0,
         "processes": tr.evaluator.processes,
         "inductor_cache": folder, "inductor_cache_files_at_start": files,
         "cache": "cold" if files == 0 else "warm" if files > 0 else "unknown",
         # the episode from an AOTInductor package (prosky.train.episode_cache), not torch.compile
         "episode_package": str(tr.evaluator.runner.package_path or "") or None,
         "graphs_compiled": graphs_compiled() - graphs0,
         "best_fitness_last": tr.history[-1]["charts/best_fitness"],
         "mean_connections_last": tr.history[-1]["neat/mean_connections"],
         "capacities_last": tr.evaluator.net.capacities}
    steps = tr.env.num_envs * scn.num_steps  # per generation; SPS = steps / the generation's seconds
    gen_s = [steps / h["charts/SPS"] for h in tr.history]
    f["slow_generations"] = [(g, round(x, 2)) for g, x in enumerate(gen_s) if x > 1.0]  # compiles
    return f


def run(args) -> dict:
    torch.set_num_threads(args.threads)
    load_start = os.getloadavg()
    t_start = time.perf_counter()
    checked = _published_env().verify_against_prosky()
    print(f"scalar env check: {checked} env steps match prosky's float64 env (rewards, obs and SEs)")

    # the whole runs first, before anything else here compiles: with TORCHINDUCTOR_CACHE_DIR an empty
    # folder the first of them compiles cold (the per-generation runs below would fill the cache)
    full = {}
    for engine, processes in [(e, p) for e in args.engines for p in args.processes] if args.full else []:
        f = full_run(engine, processes, args.seed)
        key = f"{engine}, compile, {f['processes']} proc"
        if key in full:
            print(f"full run, --processes {processes}: the same as {key!r} here; not kept")
            continue
        full[key] = f
        print(f"full run, {key}: {GENERATIONS_FULL} generations in {f['wall_s']:.1f} s "
              f"({'from an episode package; ' if f['episode_package'] else ''}"
              f"{f['cache']} inductor cache: {f['inductor_cache_files_at_start']} files in "
              f"{f['inductor_cache']}), "
              f"{f['graphs_compiled']} graphs compiled; generations over 1 s (index, s): "
              f"{f['slow_generations']}; capacities at the end {f['capacities_last']}")
    # the same whole runs with the episode cache off (torch.compile's episode), after them
    without = {}
    for engine, processes in [(e, p) for e in args.engines for p in args.processes] \
            if args.full and args.full_without_package else []:
        before = os.environ.get(episode_cache.ENV_VAR)
        os.environ[episode_cache.ENV_VAR] = "0"
        try:
            f = full_run(engine, processes, args.seed)
        finally:
            os.environ.pop(episode_cache.ENV_VAR) if before is None else \
                os.environ.__setitem__(episode_cache.ENV_VAR, before)
        key = f"{engine}, compile, {f['processes']} proc"
        without.setdefault(key, f)
        print(f"full run, {key}, PROSKY_EPISODE_CACHE=0: {GENERATIONS_FULL} generations in "
              f"{f['wall_s']:.1f} s ({f['cache']} inductor cache), {f['graphs_compiled']} graphs compiled")

    neat = None
    if args.np_generations:
        try:
            import neat
        except ImportError:  # optional benchmark dependency
            print("neat-python not installed (pip install -e .[bench]): baseline skipped")
    if neat is not None and "seed" not in inspect.signature(neat.Population).parameters:
        raise SystemExit(f"neat-python {getattr(neat, '__version__', '?')} at {neat.__file__}: this "
                         "benchmark needs 2.0's Population(config, seed=...); `pip install -e .[bench]` "
                         "installs it")
    kinds = ["math"] + ([] if args.no_numpy_env else ["numpy"])
    np_runs = {k: NeatPythonRun(neat, k, seed=args.seed) for k in kinds} if neat else {}

    ours = {}
    for engine in args.engines:
        for compile, processes in [(True, p) for p in args.processes] + [(False, 1)]:
            r = OursRun(compile, seed=args.seed, engine=engine, processes=processes)
            name = f"{engine}, compile, {r.processes} proc" if compile else f"{engine}, eager"
            if name in ours:
                print(f"ours, --processes {processes}: the same as {name!r} here; not timed twice")
                r.trainer.evaluator.close()
                continue
            t0 = time.perf_counter()
            r.trainer.step()  # first generation: includes torch.compile with compile=True
            r.first_s = time.perf_counter() - t0
            r.eval_s.clear()
            ours[name] = r
            print(f"ours {name}: construction {r.init_s:.2f} s, first generation {r.first_s:.2f} s")

    rounds = max(args.np_generations, 1)
    for i, n_ours in enumerate(_chunks(args.generations, rounds)):
        if i < args.np_generations:
            for r in np_runs.values():
                r.step()
        for r in ours.values():
            for _ in range(n_ours):
                r.step()
        done = ", ".join(f"np/{k} {1e3 * r.total_s[-1]:.0f} ms" for k, r in np_runs.items() if r.total_s)
        mine = ", ".join(f"{k} {1e3 * r.total_s[-1]:.0f} ms" for k, r in ours.items())
        print(f"round {i + 1}/{rounds}: {done}; ours {mine} (last generation)")

    # neat-python's loop on genomes as small as ours are at the end of a whole run (the published
    # config's deletions shrink them): the mean of two pruned copies of its population
    last = [f["mean_connections_last"] for f in full.values()]
    late_conns = args.late_conns or (round(last[0]) if last else 0)
    late = {}
    for k, r in np_runs.items() if late_conns else ():
        late[k] = statistics.fmean(r.eval_pruned(late_conns, seed=i) for i in range(2))
        print(f"neat-python, {k} env, genomes pruned to {late_conns} connections: "
              f"eval {1e3 * late[k]:.0f} ms")
    if np_runs and not late_conns:
        print("no late-size neat-python row: give --full (our run's last size) or --late-conns N")

    load_end = os.getloadavg()
    G = GENERATIONS_FULL
    res: dict = {"meta": {"torch": torch.__version__, "python": platform.python_version(),
                          "neat_python": getattr(neat, "__version__", None) if neat else None,
                          "cpu_count": os.cpu_count(), "threads": args.threads,
                          "platform": platform.platform(),
                          "loadavg_start": load_start, "loadavg_end": load_end,
                          "bench_wall_s": time.perf_counter() - t_start, "scalar_env_steps_checked": checked,
                          "note": "neat-python 1000-generation figures are linear extrapolations of "
                                  f"{args.np_generations} generations; ours of {args.generations} "
                                  "after the first"},
                 "neat_python": {}, "ours": {}, "full": full, "full_without_package": without}
    for k, r in np_runs.items():
        s = _summary(r.total_s, r.eval_s)
        s |= {"env": k, "mean_connections": statistics.fmean(r.connections),
              "projected_1000_s": G * s["total_ms_mean"] / 1e3,
              "projected_1000_eval_s": G * s["eval_ms_mean"] / 1e3}
        if k in late:
            s |= {"late_conns": late_conns, "late_eval_ms": 1e3 * late[k],
                  "late_projected_1000_eval_s": G * late[k]}
        res["neat_python"][k] = s
    for name, r in ours.items():
        s = _summary(r.total_s, r.eval_s)
        s |= {"compile": r.compile, "engine": r.engine, "processes": r.processes, "construction_s": r.init_s,
              "first_generation_s": r.first_s,
              "mean_connections": statistics.fmean(r.connections), "fused_rebuilds": sum(r.rebuilds),
              "recompiles": sum(r.compiles),
              "recompile_generation_s": [t for t, c in zip(r.total_s, r.compiles, strict=True) if c],
              "projected_1000_s": r.init_s + r.first_s + (G - 1) * s["total_ms_mean"] / 1e3}
        res["ours"][name] = s
    res["verdict"] = _verdict(res, args.target_s)
    return res


def _verdict(res: dict, target_s: float) -> dict:
    """Ratios and the two bars, against the plain-float neat-python baseline (the stricter one)."""
    base = res["neat_python"].get("math")
    out: dict = {"target_s": target_s}
    for name, o in res["ours"].items():
        measured = name in res["full"]
        ours_run_s = res["full"][name]["wall_s"] if measured else o["projected_1000_s"]
        v = {"ours_1000_s": ours_run_s, "ours_1000_measured": measured,
             "target_met": ours_run_s <= target_s}
        if base:
            v |= {"eval_ratio": base["eval_ms_mean"] / o["eval_ms_mean"],
                  "total_ratio": base["total_ms_mean"] / o["total_ms_mean"],
                  "run_ratio_vs_np_eval": base["projected_1000_eval_s"] / ours_run_s,
                  "run_ratio_vs_np_total": base["projected_1000_s"] / ours_run_s,
                  "bar_1_100_met": ours_run_s <= base["projected_1000_eval_s"] / 100.0}
            if "late_projected_1000_eval_s" in base:
                v |= {"run_ratio_vs_np_late_eval": base["late_projected_1000_eval_s"] / ours_run_s,
                      "bar_1_100_met_vs_late": ours_run_s <= base["late_projected_1000_eval_s"] / 100.0}
        out[name] = v
    for name, f in res["full_without_package"].items() if base else ():
        out[f"{name}, PROSKY_EPISODE_CACHE=0"] = {
            "ours_1000_s": f["wall_s"], "run_ratio_vs_np_eval": base["projected_1000_eval_s"] / f["wall_s"],
            "bar_1_100_met": f["wall_s"] <= base["projected_1000_eval_s"] / 100.0}
    return out


def markdown(res: dict) -> str:
    m = res["meta"]
    lines = [f"load average (1/5/15 min): start {' / '.join(f'{v:.2f}' for v in m['loadavg_start'])}, "
             f"end {' / '.join(f'{v:.2f}' for v in m['loadavg_end'])}; {m['cpu_count']} CPUs, "
             f"torch threads {m['threads']}, torch {m['torch']}, neat-python {m['neat_python']}", "",
             "| run | gens timed | eval ms/gen | NEAT ms/gen | total ms/gen (median, max) | first gen s "
             "| 1000-gen s | conns/genome |",
             "|---|---|---|---|---|---|---|---|"]
    for k, s in res["neat_python"].items():
        lines.append(f"| neat-python, {k} env | {s['generations']} | {s['eval_ms_mean']:.0f} | "
                     f"{s['neat_ms_mean']:.0f} | {s['total_ms_mean']:.0f} ({s['total_ms_median']:.0f}, "
                     f"{s['total_ms_max']:.0f}) | - | {s['projected_1000_s']:.0f} (extrapolated) | "
                     f"{s['mean_connections']:.0f} |")
        if "late_eval_ms" in s:
            lines.append(f"| neat-python, {k} env, genomes pruned (late-run size) | 1 (mean of 2) | "
                         f"{s['late_eval_ms']:.0f} | "
                         f"- | - | - | {s['late_projected_1000_eval_s']:.0f} (eval only, extrapolated) | "
                         f"{s['late_conns']} |")
    for k, s in res["ours"].items():
        lines.append(f"| ours, {k} | {s['generations']} | {s['eval_ms_mean']:.1f} | "
                     f"{s['neat_ms_mean']:.1f} | "
                     f"{s['total_ms_mean']:.1f} ({s['total_ms_median']:.1f}, {s['total_ms_max']:.0f}) | "
                     f"{s['first_generation_s']:.2f} | {s['projected_1000_s']:.1f} (projected) | "
                     f"{s['mean_connections']:.0f} |")
    for name, f in res["full"].items():
        how = "episode package" if f.get("episode_package") else f"{f['cache']} inductor cache"
        lines.append(f"| ours, {name}, whole run ({how}) | {f['generations']} "
                     "| - | - | "
                     f"{1e3 * f['wall_s'] / f['generations']:.1f} | - | {f['wall_s']:.1f} (measured) | "
                     f"{f['mean_connections_last']:.0f} (last) |")
    for name, f in res["full_without_package"].items():
        lines.append(f"| ours, {name}, whole run (PROSKY_EPISODE_CACHE=0: torch.compile, {f['cache']} "
                     f"inductor cache) | {f['generations']} | - | - | "
                     f"{1e3 * f['wall_s'] / f['generations']:.1f} | - | {f['wall_s']:.1f} (measured) | "
                     f"{f['mean_connections_last']:.0f} (last) |")
    lines.append("")
    v = res["verdict"]
    for name in res["full_without_package"]:
        x = v.get(f"{name}, PROSKY_EPISODE_CACHE=0")
        if x:
            lines.append(f"- ours {name}, whole run with PROSKY_EPISODE_CACHE=0: {x['ours_1000_s']:.1f} s = "
                         f"neat-python eval loop / {x['run_ratio_vs_np_eval']:.1f}: 1/100 bar "
                         f"{'met' if x['bar_1_100_met'] else 'NOT met'}")
    for name in res["ours"]:
        x = v[name]
        how = "measured" if x["ours_1000_measured"] else "projected"
        o = res["ours"][name]
        if o["compile"]:
            costs = ", ".join(f"{t:.1f}" for t in o["recompile_generation_s"])
            lines.append(f"- ours {name}: {o['recompiles']} recompile(s) during the {o['generations']} timed "
                         f"generations ({o['fused_rebuilds']} fused-rollout rebuilds)"
                         + (f", costing {costs} s" if costs else "")
                         + (f"; the whole run compiled {res['full'][name]['graphs_compiled']} graphs in this "
                            "process" if name in res["full"] else ""))
        if "eval_ratio" in x:
            lines.append(
                f"- ours {name}: neat-python eval / ours eval = {x['eval_ratio']:.1f}x, total / total = "
                f"{x['total_ratio']:.1f}x per generation; 1000-generation run "
                f"{x['ours_1000_s']:.1f} s ({how}) "
                f"= neat-python eval loop / {x['run_ratio_vs_np_eval']:.1f} (total / "
                f"{x['run_ratio_vs_np_total']:.1f}"
                + (f"; late-size eval loop / {x['run_ratio_vs_np_late_eval']:.1f}"
                   if "run_ratio_vs_np_late_eval" in x else "")
                + f"): 1/100 bar {'MET' if x['bar_1_100_met'] else 'NOT met'}"
                + (f" (against the late-size loop: {'MET' if x['bar_1_100_met_vs_late'] else 'NOT met'})"
                   if "bar_1_100_met_vs_late" in x else "")
                + f"; ~{v['target_s']:.0f} s target {'MET' if x['target_met'] else 'NOT met'}")
        else:
            lines.append(f"- ours {name}: 1000-generation run {x['ours_1000_s']:.1f} s ({how}); "
                         f"~{v['target_s']:.0f} s target {'MET' if x['target_met'] else 'NOT met'}")
    lines.append(f"- {m['note']}; ratios are against the plain-float (math) env baseline. The published "
                 "config's deletions shrink genomes over a run (ours to the last generation's size in the "
                 "table), so the early-generation extrapolation overstates a run's evaluation loop on "
                 "genomes of our size and the pruned late-size row (neat-python's loop on genomes pruned to "
                 "our last generation's size) understates it. neat-python 2.0's own run breeds with 2.0's "
                 "crossover rule, whose genomes shrink to about a dozen connections: neither row is that "
                 "run. The whole runs are timed first, so an empty TORCHINDUCTOR_CACHE_DIR makes the first "
                 "cold; they leave out the interpreter's start and torch's import, as neat-python's rows "
                 "do. neat-python 2.0.0 reads the INI's missing "
                 "single_structural_mutation as the truthy string 'false'.")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, default=50, help="our timed generations after the first")
    ap.add_argument("--np-generations", type=int, default=3,
                    help="neat-python timed generations (0: no neat-python baseline)")
    ap.add_argument("--full", action="store_true", help="also run our whole 1000-generation experiment")
    ap.add_argument("--full-without-package", action="store_true",
                    help="with --full, also each whole run with PROSKY_EPISODE_CACHE=0 (torch.compile's "
                         "episode), after them")
    ap.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    ap.add_argument("--no-numpy-env", action="store_true", help="skip the numpy-flavoured baseline env")
    ap.add_argument("--target-s", type=float, default=15.0, help="the whole-run time target, seconds")
    ap.add_argument("--late-conns", type=int, default=0,
                    help="connections per genome of the pruned late-run neat-python row (0: with --full our "
                         "whole run's last mean, else no such row)")
    ap.add_argument("--engines", nargs="+", choices=list(ENGINES), default=["tables"],
                    help="our NEAT engines to time (side by side)")
    ap.add_argument("--processes", nargs="+", type=int, default=[0],
                    help="evaluation processes of the compiled runs (0: the library's default), side by side")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="runs/bench_neat_vs_neatpython.json")
    args = ap.parse_args(argv)
    for name, low in (("generations", 1), ("np_generations", 0), ("late_conns", 0), ("threads", 1)):
        if getattr(args, name) < low:
            ap.error(f"argument --{name.replace('_', '-')}: must be >= {low}, got {getattr(args, name)}")
    res = run(args)
    print()
    print(markdown(res))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=1))
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
