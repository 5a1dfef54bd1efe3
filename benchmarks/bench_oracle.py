"""Time the oracle's two bounds over the R_min sweep and print static optimum, episode bound,
constructive policy and SoA per r (Gbit/s).

    python benchmarks/bench_oracle.py [--scenario reference_code] [--rmin 0 0.5 1 1.5 2 2.5 3]
        [--threads 1] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from prosky.baselines.episode import episode_upper_bound
from prosky.baselines.soa import soa
from prosky.baselines.static import static_optimum
from prosky.sim import presets

RMINS = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0)


def _fmt(v) -> str:
    return "   -  " if v is None else f"{v:6.2f}"


def bench(scenario: str, rmins: tuple[float, ...]) -> list[dict]:
    """One row per r: values in Gbit/s and the seconds each bound took."""
    rows = []
    for r in rmins:
        scn = presets.get(scenario, rmin=r)
        t0 = time.perf_counter()
        st = static_optimum(scn)
        t1 = time.perf_counter()
        ep = episode_upper_bound(scn)
        t2 = time.perf_counter()
        sa = soa(scn)
        rows.append({
            "rmin": r, "static_optimum_gbps": st["static_optimum_gbps"],
            "grid_share_gbps": st["grid_share_gbps"],
            "episode_upper_bound_gbps": ep["episode_upper_bound_gbps"],
            "episode_upper_bound_unconstrained_gbps": ep["episode_upper_bound_unconstrained_gbps"],
            "constructive_gbps": ep["constructive_gbps"], "gap_gbps": ep["gap_gbps"],
            "soa_gbps": sa["sum_rate_gbps"] if sa["feasible"] else None, "soa_raw_gbps": sa["sum_rate_gbps"],
            "static_s": t1 - t0, "episode_s": t2 - t1,
        })
    return rows


def main() -> None:
    """Parse arguments, run the sweep, print the table (and JSON on the last line with --json)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="reference_code")
    ap.add_argument("--rmin", type=float, nargs="*", default=list(RMINS))
    ap.add_argument("--threads", type=int, default=1, help="torch intra-op threads (small tensors: 1)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    t0 = time.perf_counter()
    rows = bench(args.scenario, tuple(args.rmin))
    total = time.perf_counter() - t0
    print(f"scenario={args.scenario} threads={args.threads}  (Gbit/s; SoA '-' where it misses rmin)")
    print("    r | static  grid-sh | ep.bound  ep.free | constr   gap  |  SoA   | t_static t_episode")
    for w in rows:
        free = w["episode_upper_bound_unconstrained_gbps"]
        print(f"{w['rmin']:5.2f} | {_fmt(w['static_optimum_gbps'])} {_fmt(w['grid_share_gbps'])} | "
              f"{_fmt(w['episode_upper_bound_gbps'])}   {_fmt(free)} | "
              f"{_fmt(w['constructive_gbps'])} {w['gap_gbps']:6.3f} | {_fmt(w['soa_gbps'])} | "
              f"{w['static_s']:7.2f}s {w['episode_s']:8.2f}s")
    print(f"total {total:.2f}s for {len(rows)} values of r (static + episode bound + constructive + SoA)")
    if args.json:
        print(json.dumps({"scenario": args.scenario, "rows": rows, "wall_s": total}))


if __name__ == "__main__":
    main()
