"""The per-step reward: the paper's equation and the published code's variant."""

from __future__ import annotations

import torch


def reward(se: torch.Tensor, rmin: float, w_r: float, w_s: float, w_u: float,
           kind: str = "paper") -> torch.Tensor:
    """Reward [B] from per-user SE [B, U] (bit/s/Hz) and the minimum SE rmin.

    paper:          w_r sum(SE) 1(all meet rmin) + w_s #(meet rmin) + w_u sum_{SE < rmin} SE
    reference_code: w_r sum(SE) 1(all meet rmin) + w_s #(meet rmin) + w_u sum(SE)   (every user's SE)
    """
    sat = se >= rmin  # [B, U]
    total = se.sum(-1)  # [B]
    r = w_r * total * sat.all(-1) + w_s * sat.sum(-1)
    if kind == "paper":
        return r + w_u * torch.where(sat, 0.0, se).sum(-1)
    if kind == "reference_code":
        return r + w_u * total
    raise ValueError(f"reward: unknown kind {kind!r}")
