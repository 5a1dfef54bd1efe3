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
    path gains [B, U] at pos (None where the layout reads none and they would need a LoS draw), per-user
    shares alpha [B, U] and optionally state = cat([pos, share], 1) [B, 3 + K] (the env's own state
    tensor; saves a copy)."""

    pos: torch.Tensor
    share: torch.Tensor
    users: torch.Tensor
    gain: torch.Tensor | None
    alpha: torch.Tensor
    state: torch.Tensor | None = None


_COLUMNS: dict[tuple[int, int, str], torch.Tensor] = {}


def _columns(U: int, K: int, device: torch.device) -> torch.Tensor:
    """State columns of the raw layout: x, y per user, then share_1 .. share_K, then h. [2 U + K + 1]"""
    key = (U, K, str(device))
    if key not in _COLUMNS:
        _COLUMNS[key] = torch.tensor([0, 1] * U + list(range(3, 3 + K)) + [2], device=device)
    return _COLUMNS[key]


def _raw(s: ObsInput, with_tail: bool) -> torch.Tensor:
    """[x, y, ..., x, y (U times)(, share_1 .. share_K, h)] minus [u_1, ..., u_U, 0 ...], [B, 2 U (+ K + 1)].

    One gather of state columns and an in-place subtraction: several times faster than broadcasting
    pos [B, 1, 2] against users [B, U, 2] and concatenating (bit-identical numbers).
    """
    U, K = s.users.shape[-2], s.share.shape[-1]
    state = s.state if s.state is not None else torch.cat([s.pos, s.share], dim=1)  # [B, 3 + K]
    cols = _columns(U, K, state.device)
    out = state.index_select(1, cols if with_tail else cols[: 2 * U])  # [B, 2 U (+ K + 1)]
    out[:, : 2 * U] -= s.users.reshape(-1, 2 * U)
    return out


def reference_code(scn: Scenario, s: ObsInput) -> torch.Tensor:
    """Published layout, raw numbers: [dx_1, dy_1, ..., dx_U, dy_U, share_1 .. share_K, h] (UAV minus
    user); 11 numbers for 4 users."""
    return _raw(s, with_tail=True)


def paper(scn: Scenario, s: ObsInput) -> torch.Tensor:
    """The paper's state, scaled to O(1): per user [dx / L, dy / L, alpha, gain_dB / 40] then h / L.

    L = area_max - area_min; gain_dB is 10 log10(g / g_max) with g_max the gain straight above a user
    at h_min, so it lies in about [-1, 0] over the area; 4 U + 1 numbers.
    """
    if s.gain is None:
        raise ValueError("observation: 'paper' reads the path gains, and none were given")
    span = scn.area_max - scn.area_min
    d = _raw(s, with_tail=False).view(-1, s.users.shape[-2], 2) / span  # [B, U, 2]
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
    return [name for u in range(U)
            for name in (f"dx{u}/L", f"dy{u}/L", f"alpha{u}", f"gain_db{u}/40")] + ["h/L"]
