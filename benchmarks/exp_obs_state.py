"""How the UAV hovers once it is near the optimum, with the published observation and with the current state.

    python benchmarks/exp_obs_state.py [--rmin 0] [--seeds 3] [--generations 1000] [--settle 100]

Every move changes x and y by one step (the action table has no "stay"), so a UAV at the best point
must leave it every other step: the best it can do there is a 2-cycle between the optimum and its best
diagonal neighbour. Under the published code's timing the observation a network gets after a step
shows the state before that step's move, so it sees where the UAV was one move ago. A network that
turns back when it sees itself past the optimum then turns one step late: it swings over three steps
each way instead of one. With `obs_state='current'` the same simple rule gives the 2-cycle.

For each observation state, `--seeds` populations (seeds 0..K-1, pop 50, `reference_code` at P_T = 20
dBm, the trainer's default config, the compiled evaluation as `prosky train neat` uses it from 50
generations) are trained together for `--generations`; each champion runs one
greedy episode (float32, as exported), and over the steps from `--settle` on the script reports the
mean summed SE, the x and y span of the positions the rates were taken at, and the period of the
x coordinate, against the best 2-cycle at the static optimum (each point at its best split) and the
per-step maximum there. Prints one line per champion and a JSON object last.
"""

from __future__ import annotations

import argparse
import json
import statistics

import torch

from prosky.baselines.oracle import evaluate as oracle
from prosky.baselines.split import evaluate_positions
from prosky.neat import compile_genome
from prosky.sim import UavNomaEnv, presets
from prosky.sim.metrics import sum_rate_gbps
from prosky.train.neat_trainer import NeatTrainer, neat_config_for


def hover_values(scn) -> dict:
    """SE at the static optimum and at its four diagonal neighbours (h at h_min, best split each)."""
    opt = oracle(scn, constructive=False)
    x, y, h = opt["position"]
    pts = [(x, y)] + [(x + dx * scn.step_xy, y + dy * scn.step_xy) for dx in (-1, 1) for dy in (-1, 1)]
    pos = torch.tensor([[px, py, h] for px, py in pts], dtype=torch.float64)
    sp = evaluate_positions(scn, pos)
    v = torch.where(sp.feasible, sp.total, sp.total_free).tolist()
    return {"optimum": [x, y, h], "se_optimum": v[0], "se_best_neighbour": max(v[1:]),
            "se_best_2cycle": (v[0] + max(v[1:])) / 2}


def period(xs: list[float]) -> int | None:
    """Smallest p with xs[i] == xs[i + p] for every i (None if none up to half the length)."""
    for p in range(1, len(xs) // 2 + 1):
        if all(a == b for a, b in zip(xs[:-p], xs[p:], strict=True)):
            return p
    return None


@torch.no_grad()
def champion_hover(genome, config, scn, settle: int) -> dict:
    env = UavNomaEnv(scn, num_envs=1, seed=0)
    net = compile_genome(genome, config).to(torch.float32)
    obs, _ = env.reset()
    se, xy = [], []
    for _ in range(scn.num_steps):
        obs, _, _, _, info = env.step(net(obs).argmax(-1))
        se.append(float(info["se"].sum()))
        xy.append(info["position"][0, :2].tolist())
    tail, pos = se[settle:], xy[settle:]
    xs, ys = [p[0] for p in pos], [p[1] for p in pos]
    return {"sum_rate_gbps": float(sum_rate_gbps(torch.tensor(statistics.fmean(se)), scn)),
            "settled_se": statistics.fmean(tail), "x_span": max(xs) - min(xs), "y_span": max(ys) - min(ys),
            "x_period": period(xs), "settled_positions": len({tuple(p) for p in pos})}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rmin", type=float, default=0.0)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--generations", type=int, default=1000)
    ap.add_argument("--settle", type=int, default=100, help="steps left out before the hover is measured")
    args = ap.parse_args(argv)
    if not 0 <= args.settle < presets.reference_code().num_steps - 1:
        ap.error(f"--settle: must lie in [0, {presets.reference_code().num_steps - 2}] (got {args.settle})")
    torch.set_num_threads(1)
    out = {"rmin": args.rmin, "generations": args.generations, "settle": args.settle, "by_state": {}}
    for state in ("rates", "current"):
        scn = presets.reference_code(rmin=args.rmin, obs_state=state)
        config = neat_config_for(scn)
        # compiled, as train neat and bench_quality train: eager float32 rounds otherwise, and a seed
        # could take another course
        trainer = NeatTrainer(scn, config, list(range(args.seeds)), compile=True)
        trainer.run(args.generations)
        rows = [champion_hover(g, config, scn, args.settle) for g in trainer.champions()]
        for seed, row in enumerate(rows):
            print(f"obs_state {state:7s} seed {seed}: {row['sum_rate_gbps']:.3f} Gbit/s, settled SE "
                  f"{row['settled_se']:.3f}, x span {row['x_span']:g}, y span {row['y_span']:g}, x period "
                  f"{row['x_period']}, {row['settled_positions']} positions", flush=True)
        out["by_state"][state] = rows
    out.update(hover_values(presets.reference_code(rmin=args.rmin)))
    print(f"at the optimum {out['optimum']}: per-step SE {out['se_optimum']:.3f}, best 2-cycle "
          f"{out['se_best_2cycle']:.3f}")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
