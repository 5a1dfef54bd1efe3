"""UavNomaEnv throughput: env-steps/s = num_envs * steps / seconds, random actions, eager and compiled.

    python benchmarks/bench_env.py [--out runs/bench_env.json] [--sizes 50,500,5000,50000]
                                   [--threads 1,2] [--modes eager,compile] [--scenario reference_code]
                                   [--target-s 0.6] [--repeats 3] [--device cpu]

Each cell is the best of `--repeats` timed runs of whole episodes' steps (resets included), after a
warm-up that also triggers the torch.compile of the step. Prints a markdown table and writes JSON.
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import platform
import time
from pathlib import Path

import torch

from prosky.sim import UavNomaEnv, presets


def _parse_list(text: str, kind=int) -> list:
    return [kind(v) for v in text.split(",") if v]


def time_env(env: UavNomaEnv, steps: int, repeats: int, seed: int = 0) -> float:
    """Best seconds per env.step over `repeats` runs of `steps` steps (resetting at episode ends)."""
    g = torch.Generator().manual_seed(seed)
    acts = torch.randint(0, env.num_actions, (steps, env.num_envs), generator=g)  # [T, B]
    best = float("inf")
    for _ in range(repeats):
        env.reset()
        t0 = time.perf_counter()
        for t in range(steps):
            env.step(acts[t])
            if env.t >= env.scenario.num_steps:
                env.reset()
        best = min(best, (time.perf_counter() - t0) / steps)
    return best


def bench(sizes: list[int], threads: list[int], modes: list[str], scenario: str, target_s: float,
          repeats: int, device: str) -> list[dict]:
    """One row per (threads, mode, num_envs)."""
    scn = presets.get(scenario, rmin=0.5)
    can_compile = "compile" in inspect.signature(UavNomaEnv).parameters
    rows = []
    for n_threads in threads:
        torch.set_num_threads(n_threads)
        for mode in modes:
            for B in sizes:
                row = dict(threads=n_threads, mode=mode, num_envs=B, scenario=scenario, device=device)
                if mode == "compile" and not can_compile:
                    rows.append(row | dict(error="UavNomaEnv has no compile option"))
                    continue
                kw = {"compile": True} if mode == "compile" else {}
                t0 = time.perf_counter()
                env = UavNomaEnv(scn, num_envs=B, device=device, **kw)
                probe = time_env(env, 5, 1)  # warm-up (and compile)
                warm_s = time.perf_counter() - t0
                probe = time_env(env, 5, 1)
                steps = int(min(600, max(10, target_s / max(probe, 1e-7))))
                sec = time_env(env, steps, repeats)
                rows.append(row | dict(steps=steps, us_per_step=sec * 1e6, env_steps_per_s=B / sec,
                                       warmup_s=warm_s))
    return rows


def table(rows: list[dict]) -> str:
    """Markdown: one line per num_envs, one column per (mode, threads)."""
    cols = sorted({(r["mode"], r["threads"]) for r in rows}, key=lambda c: (c[0] != "eager", c))
    sizes = sorted({r["num_envs"] for r in rows})
    cell = {(r["mode"], r["threads"], r["num_envs"]): r for r in rows}
    head = "| num_envs | " + " | ".join(f"{m} {t}T" for m, t in cols) + " | best |"
    out = [head, "|" + "---|" * (len(cols) + 2)]
    for B in sizes:
        vals = []
        best, best_v = "", 0.0
        for m, t in cols:
            r = cell.get((m, t, B), {})
            v = r.get("env_steps_per_s")
            vals.append(f"{v:,.0f} ({r['us_per_step']:.0f} us)" if v else "n/a")
            if v and v > best_v:
                best, best_v = f"{m} {t}T", v
        out.append(f"| {B:,} | " + " | ".join(vals) + f" | {best} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="runs/bench_env.json")
    p.add_argument("--sizes", default="50,500,5000,50000")
    p.add_argument("--threads", default="1,2")
    p.add_argument("--modes", default="eager,compile")
    p.add_argument("--scenario", default="reference_code")
    p.add_argument("--target-s", type=float, default=0.6, help="seconds per timed run")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--device", default="cpu")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    rows = bench(_parse_list(args.sizes), _parse_list(args.threads), _parse_list(args.modes, str),
                 args.scenario, args.target_s, args.repeats, args.device)
    md = table(rows)
    print(md)
    meta = dict(torch=torch.__version__, python=platform.python_version(), cpu_count=os.cpu_count(),
                total_s=time.perf_counter() - t0)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(dict(meta=meta, rows=rows, table=md), indent=1))
    print(f"\nwrote {out} in {meta['total_s']:.0f} s")


if __name__ == "__main__":
    main()
