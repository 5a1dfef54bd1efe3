"""The fused episode through torch.compile against the same episode as an AOTInductor package, side by side.

    python benchmarks/bench_aoti.py [--rounds 30] [--pop 50] [--out runs/bench_aoti.json]

The work: the published experiment's evaluation (presets.reference_code(), pop --pop, the published
config's first generation, 300 steps, one env per genome) as prosky runs it: `PopulationEvaluator(
compile=True, processes=1)`, whose episode is one `torch.compile`d `torch.while_loop` with its loop in
C++ (inductor's cpp_wrapper). The same episode is then built into an AOTInductor package as
`prosky.train.episode_cache` builds one (`build`: `torch.export` of `EpisodeRunner.rollout_fn`, then
`torch._inductor.aoti_compile_and_package`), which a fresh process loads with torch's C++ package loader
(`episode_cache.load`), without importing dynamo or inductor. Timed: the first torch.compile'd
evaluation (cold or warm: it uses inductor's on-disk cache as it finds it), the package's build
(AOTInductor keeps no cache of its builds: every package is compiled afresh), and, in the fresh
process, `import torch`,
the load and the first episode. Then, in this process, --rounds episodes of each path, alternating
(min and median ms); the two paths' fitnesses are compared. Prints a markdown table; writes JSON to --out.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch

from prosky.cli import int_at_least
from prosky.neat.tables import TablePopulation
from prosky.sim import UavNomaEnv, presets
from prosky.train import episode_cache
from prosky.train.episode_runner import start_episode
from prosky.train.evaluator import PopulationEvaluator
from prosky.train.neat_trainer import neat_config_for

# This measures torch.compile's episode against a package built here: no episode packages from
# prosky.train.episode_cache, nor builder processes beside it, here or in the processes it starts.
os.environ["PROSKY_EPISODE_CACHE"] = "0"

#: The fresh process: load the package without dynamo or inductor, run it on the saved inputs.
LOADER = r"""
import json, sys, time
t0 = time.perf_counter()
import torch

t1 = time.perf_counter()
torch.set_num_threads(1)
from pathlib import Path
from prosky.train.episode_cache import load
package, inputs = sys.argv[1], sys.argv[2]
loader = load(Path(package))
t2 = time.perf_counter()
flat = torch.load(inputs)
t3 = time.perf_counter()
out = loader.run(flat["inputs"])
t4 = time.perf_counter()
diff = max(float((a - b).abs().max()) for a, b in zip(out, flat["outputs"]))
print(json.dumps({"import_torch_s": t1 - t0, "import_and_load_s": t2 - t1, "first_episode_s": t4 - t3,
                  "max_abs_diff_vs_this_process": diff,
                  "dynamo_imported": "torch._dynamo" in sys.modules,
                  "inductor_imported": "torch._inductor" in sys.modules}))
"""


def episode_inputs(env: UavNomaEnv, params) -> list[torch.Tensor]:
    """A fresh episode's carried tensors (`start_episode`, as `EpisodeRunner.run` starts them) and the
    genomes' tensors."""
    return [*start_episode(env)[1], *params]


def fitness_of(out, T: int) -> torch.Tensor:
    """Mean reward per step of each genome (one env each), from the rollout's outputs."""
    return out[3] / T


def run(args) -> dict:
    torch.set_num_threads(1)
    scn = presets.reference_code()
    cfg = neat_config_for(scn, pop_size=args.pop)
    genomes = TablePopulation(cfg, seed=0).ask()
    env = UavNomaEnv(scn, num_envs=args.pop)
    ev = PopulationEvaluator(env, cfg, args.pop, compile=True, processes=1)
    t = time.perf_counter()
    fit_compile, _ = ev.evaluate(genomes)
    first_compile = time.perf_counter() - t
    net = ev.net
    params, spec = net.params(), net.spec
    request = ev.runner.build_request(params, spec)

    with tempfile.TemporaryDirectory() as tmp:
        package = Path(tmp) / "episode.pt2"
        t = time.perf_counter()
        episode_cache.build(request, package)
        build_s = time.perf_counter() - t
        loader = episode_cache.load(package)
        T = scn.num_steps

        def aoti_episode() -> torch.Tensor:
            return fitness_of(loader.run(episode_inputs(ev.block_env, params)), T)

        fit_aoti = aoti_episode()
        inputs = episode_inputs(ev.block_env, params)
        outputs = loader.run([t.clone() for t in inputs])
        torch.save({"inputs": inputs, "outputs": outputs}, os.path.join(tmp, "inputs.pt"))
        cmd = [sys.executable, "-c", LOADER, str(package), os.path.join(tmp, "inputs.pt")]
        done = subprocess.run(cmd, check=True, capture_output=True, text=True)
        fresh = json.loads(done.stdout.splitlines()[-1])
        times: dict[str, list[float]] = {"torch.compile": [], "AOTInductor": []}
        paths = (("torch.compile", lambda: ev.runner.run(params, spec)), ("AOTInductor", aoti_episode))
        for _ in range(args.rounds):
            for name, fn in paths:
                t = time.perf_counter()
                fn()
                times[name].append(time.perf_counter() - t)

    ms = {k: {"min": min(v) * 1e3, "median": statistics.median(v) * 1e3} for k, v in times.items()}
    return {
        "pop": args.pop, "rounds": args.rounds, "machine": platform.processor() or platform.machine(),
        "torch": torch.__version__, "inductor_options_aoti": request.options,
        "first_evaluation_torch_compile_s": first_compile, "build_s": build_s,
        "fresh_process": fresh, "episode_ms": ms,
        "aoti_over_compile_median": ms["AOTInductor"]["median"] / ms["torch.compile"]["median"],
        "fitness_max_abs_diff": float((fit_aoti - fit_compile).abs().max()),
        "fitness_max_abs": float(fit_compile.abs().max()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=30, help="episodes of each path, alternating")
    ap.add_argument("--pop", type=int_at_least(2), default=50,
                    help="genomes (one env each); at least 2 (the published config's elitism)")
    ap.add_argument("--out", type=Path, default=Path("runs/bench_aoti.json"), help="where the JSON goes")
    args = ap.parse_args()
    if args.rounds < 1 or args.pop < 1:
        ap.error("--rounds and --pop: must be integers >= 1")
    r = run(args)
    f, ms = r["fresh_process"], r["episode_ms"]
    print("| path | episode ms (min / median) | one-time cost in a process |")
    print("|---|---|---|")
    tc, pk = ms["torch.compile"], ms["AOTInductor"]
    first = r["first_evaluation_torch_compile_s"]
    print(f"| torch.compile (prosky) | {tc['min']:.2f} / {tc['median']:.2f} | first evaluation {first:.1f} s "
          "(dynamo's trace and inductor's cache lookup, or its compile) |")
    print(f"| AOTInductor package | {pk['min']:.2f} / {pk['median']:.2f} | building it (export and compile): "
          f"{r['build_s']:.1f} s; a fresh process: import of prosky.train.episode_cache and load "
          f"{f['import_and_load_s'] * 1e3:.1f} ms, first episode {f['first_episode_s'] * 1e3:.1f} ms (dynamo "
          f"imported: {f['dynamo_imported']}) |")
    print(f"\nAOTInductor / torch.compile episode (medians): {r['aoti_over_compile_median']:.3f}; fitness "
          f"max abs difference {r['fitness_max_abs_diff']:.3g} (of fitnesses up to "
          f"{r['fitness_max_abs']:.1f}); the fresh process's outputs against this one's: "
          f"{f['max_abs_diff_vs_this_process']:.3g}; its import of torch {f['import_torch_s']:.2f} s")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(args.out.name + ".tmp")
    tmp.write_text(json.dumps(r, indent=2))
    tmp.replace(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
