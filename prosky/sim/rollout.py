"""Run a policy through whole episodes of a batched env and collect the episode metrics."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from .env import UavNomaEnv
from .metrics import energy_efficiency, sum_rate_gbps

#: policy(obs [B, obs_dim], t) -> actions LongTensor [B]
Policy = Callable[[torch.Tensor, int], torch.Tensor]


@dataclass
class EpisodeResult:
    """Per-env episode results: mean reward [B], mean per-user SE [B, U], sum rate and EE [B], and the
    steps at which every user's SE met the scenario's rmin [B] (the sum rate counts every step's)."""

    mean_reward: torch.Tensor
    mean_se: torch.Tensor
    sum_rate_gbps: torch.Tensor
    ee_gbit_per_joule: torch.Tensor
    steps_meeting_rmin: torch.Tensor
    actions: torch.Tensor | None = None  # [T, B] when recorded
    se_trace: torch.Tensor | None = None  # [T, B, U] when recorded

    def summary(self, index: int = 0) -> dict:
        """JSON-able numbers of one env."""
        return {
            "sum_rate_gbps": float(self.sum_rate_gbps[index]),
            "se_bps_hz": float(self.mean_se[index].sum()),
            "ee_gbit_per_joule": float(self.ee_gbit_per_joule[index]),
            "rates": [float(v) for v in self.mean_se[index]],
            "mean_reward": float(self.mean_reward[index]),
            "steps_meeting_rmin": int(self.steps_meeting_rmin[index]),
        }


@torch.no_grad()
def rollout(env: UavNomaEnv, policy: Policy, record: bool = False) -> EpisodeResult:
    """Reset `env`, run `policy` for one episode, return the per-env results."""
    obs, _ = env.reset()
    T = env.scenario.num_steps
    total_r = torch.zeros(env.num_envs, dtype=env.dtype, device=env.device)
    total_se = torch.zeros(env.num_envs, env.num_users, dtype=env.dtype, device=env.device)
    met = torch.zeros(env.num_envs, dtype=torch.long, device=env.device)
    acts, ses = [], []
    for t in range(T):
        a = policy(obs, t)
        obs, r, _, _, info = env.step(a)
        total_r += r
        total_se += info["se"]
        met += (info["se"] >= env.scenario.rmin).all(-1)
        if record:
            acts.append(a.clone())
            ses.append(info["se"].clone())
    mean_se = total_se / T
    rate = sum_rate_gbps(mean_se.sum(-1), env.scenario)
    return EpisodeResult(total_r / T, mean_se, rate, energy_efficiency(rate, env.scenario), met,
                         torch.stack(acts) if record else None, torch.stack(ses) if record else None)
