"""Observation layouts, as a name -> function registry over the env's state tensors."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from .channel import max_path_gain
from .scenario import Scenario


@dataclass(frozen=True)
class ObsInput:
    """What an observation may read: UAV pos [B, 3], pair shares [B, K], users [B, U, 2],
    path gains [B, U] and per-user shares alpha [B, U]."""

    pos: torch.Tensor
    share: torch.Tensor
    users: torch.Tensor
    gain: torch.Tensor
    alpha: torch.Tensor


def reference_code(scn: Scenario, s: ObsInput) -> torch.Tensor:
    """Published layout, raw numbers: [dx_1, dy_1, ..., dx_U, dy_U, share_1 .. share_K, h] (UAV minus
    user); 11 numbers for 4 users."""
    d = s.pos[:, None, :2] - s.users  # [B, U, 2]
    return torch.cat([d.flatten(1), s.share, s.pos[:, 2:3]], dim=1)


def paper(scn: Scenario, s: ObsInput) -> torch.Tensor:
    """The paper's state, scaled to O(1): per user [dx / L, dy / L, alpha, gain_dB / 40] then h / L.

    L = area_max - area_min; gain_dB is 10 log10(g / g_max) with g_max the gain straight above a user
    at h_min, so it lies in about [-1, 0] over the area; 4 U + 1 numbers.
    """
    span = scn.area_max - scn.area_min
    d = (s.pos[:, None, :2] - s.users) / span  # [B, U, 2]
    g = 10.0 * torch.log10(s.gain / max_path_gain(scn)) / 40.0  # [B, U]
    per_user = torch.cat([d, s.alpha[..., None], g[..., None]], dim=-1)  # [B, U, 4]
    return torch.cat([per_user.flatten(1), s.pos[:, 2:3] / span], dim=1)


#: name -> (function, size(U, K)).
OBSERVATIONS: dict[str, tuple[Callable[[Scenario, ObsInput], torch.Tensor], Callable[[int, int], int]]] = {
    "reference_code": (reference_code, lambda u, k: 2 * u + k + 1),
    "paper": (paper, lambda u, k: 4 * u + 1),
}


def obs_dim(scn: Scenario) -> int:
    """Length of the observation vector for this scenario."""
    return OBSERVATIONS[scn.observation][1](scn.num_users, scn.num_pairs)


def observe(scn: Scenario, s: ObsInput) -> torch.Tensor:
    """The scenario's observation [B, obs_dim]."""
    return OBSERVATIONS[scn.observation][0](scn, s)


def describe(scn: Scenario) -> list[str]:
    """Names of the observation's entries, in order (stored with champions)."""
    U, K = scn.num_users, scn.num_pairs
    if scn.observation == "reference_code":
        return [f"{a}{u}" for u in range(U) for a in ("dx", "dy")] + [f"share{k}" for k in range(K)] + ["h"]
    return [f"{a}{u}" for u in range(U) for a in ("dx/L", "dy/L", "alpha", "gain_db/40")] + ["h/L"]
