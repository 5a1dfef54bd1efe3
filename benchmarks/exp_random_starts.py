"""Experiment: train the published experiment from several start states per genome (does it help?).

    python benchmarks/exp_random_starts.py --rmin 2 --starts 5 --vary pos [--generations 1000] [--seeds 10]

Every genome runs `--starts` episodes a generation (fitness: their mean): the first from the published
start (50, 50, 50, shares 0.5), the others from fixed random ones drawn once (seed 1234): x, y uniform
on the 0..99 grid and h on 10..50, and with `--vary shares` also each pair's share uniform on
0, 0.01, .., 1. The published config, pop 50, seeds 0..K-1 evolving together (table engine, 1
evaluation process). The champions (best mean fitness) then run one greedy episode from the published
start; prints one JSON line at generations 200, 500 and the last: mean, std, the seeds' rates in
Gbit/s and the episode bound. The other start states are set by wrapping `UavNomaEnv.reset` for envs
whose count is a multiple of `--starts` (the trainer's, not the single-env champion episodes): an
experiment, not a library feature; benchmarks/MEASUREMENTS.md (and the README's Results) report
what it gave.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch

from prosky.baselines.oracle import episode_bound_gbps
from prosky.sim import env as env_module
from prosky.sim import presets
from prosky.sim.channel import path_gain
from prosky.sim.noma import user_shares
from prosky.sim.observation import ObsInput, observe
from prosky.train.neat_trainer import NeatTrainer, neat_config_for
from prosky.train.run_neat import champion_episode


def start_states(scn, n: int, vary: str) -> torch.Tensor:
    """[n, 3 + K]: the published start, then n - 1 random ones (fixed by seed 1234)."""
    g = torch.Generator().manual_seed(1234)
    K = scn.num_pairs
    start = torch.tensor(list(scn.start) + [scn.alpha_init] * K).repeat(n, 1)
    start[1:, 0:2] = torch.randint(0, 100, (n - 1, 2), generator=g).float()
    start[1:, 2] = torch.randint(10, 51, (n - 1,), generator=g).float()
    if vary == "shares":
        start[1:, 3:] = torch.randint(0, 101, (n - 1, K), generator=g).float() / 100
    return start


def use_starts(start: torch.Tensor) -> None:
    """Every env whose count is a multiple of len(start) (and > 1) resets env i to start[i % n]."""
    n, reset = len(start), env_module.UavNomaEnv.reset

    def reset_from(self, seed=None, users=None):
        obs, info = reset(self, seed, users)
        if self.num_envs % n == 0 and self.num_envs > 1:
            self._state = start.to(self.dtype).repeat(self.num_envs // n, 1).contiguous()
            gain = path_gain(self.scenario, self.pos, self.users, self.generator)
            self._alpha = user_shares(self.share, self.clusters, self.num_users)
            obs = observe(self.scenario, ObsInput(self.pos, self.share, self.users, gain, self._alpha,
                                                  self._state))
        return obs, info

    env_module.UavNomaEnv.reset = reset_from


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rmin", type=float, default=2.0)
    ap.add_argument("--starts", type=int, default=5)
    ap.add_argument("--vary", choices=("pos", "shares"), default="pos")
    ap.add_argument("--generations", type=int, default=1000)
    ap.add_argument("--seeds", type=int, default=10)
    args = ap.parse_args()
    if args.starts < 2 or args.generations < 1 or args.seeds < 1:
        ap.error("--starts must be >= 2, --generations and --seeds >= 1")
    torch.set_num_threads(1)
    scn = presets.reference_code(rmin=args.rmin)
    start = start_states(scn, args.starts, args.vary)
    print("starts", start.tolist(), flush=True)
    use_starts(start)
    config = neat_config_for(scn)
    t0 = time.perf_counter()
    trainer = NeatTrainer(scn, config, list(range(args.seeds)), envs_per_genome=args.starts, compile=True,
                          processes=1)
    for mark in sorted({m for m in (200, 500) if m < args.generations} | {args.generations}):
        trainer.run(mark)
        rates = [champion_episode(g, config, scn, "cpu")["sum_rate_gbps"] for g in trainer.champions()]
        print(json.dumps({"rmin": args.rmin, "starts": args.starts, "vary": args.vary, "gen": mark,
                          "mean": statistics.fmean(rates), "std": statistics.pstdev(rates),
                          "rates": [round(x, 2) for x in rates], "bound": episode_bound_gbps(scn),
                          "s": round(time.perf_counter() - t0)}), flush=True)


if __name__ == "__main__":
    main()
