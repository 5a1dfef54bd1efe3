"""NOMA clusters, power shares and SIC spectral efficiency as pure tensor functions."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from .channel import LN2, distance


@dataclass(frozen=True)
class Clusters:
    """Cluster structure of B layouts of U users: K two-user pairs and at most one single user.

    first, second [B, K]: user indices of each pair (first < second; the state's share belongs to
    `first`). partner [B, U]: the other user of each user's cluster (itself when alone).
    is_first [B, U]: True for a pair's first user and for a single user (SIC tie-break: on equal
    gains the first user is decoded as the strong one). pair [B, U]: the pair each user belongs to
    (0 for a single user, whose partner is itself).
    """

    first: torch.Tensor
    second: torch.Tensor
    partner: torch.Tensor
    is_first: torch.Tensor
    pair: torch.Tensor

    @property
    def num_pairs(self) -> int:
        """K."""
        return self.first.shape[-1]


def make_clusters(users: torch.Tensor, scheme: str = "index", reference: torch.Tensor | None = None,
                  metric: str = "euclidean") -> Clusters:
    """Pair users [B, U, 2] into clusters.

    'index': (0, 1), (2, 3), ...; 'near_far': users sorted by distance from `reference` [B, 3] (the
    UAV start), nearest paired with farthest, next nearest with next farthest. An odd count leaves
    one single-user cluster (the last user for 'index', the median user for 'near_far').
    """
    B, U, _ = users.shape
    K = U // 2
    dev = users.device
    if scheme == "index":
        order = torch.arange(U, device=dev).expand(B, U)
        a, b = order[:, 0 : 2 * K : 2], order[:, 1 : 2 * K : 2]
    elif scheme == "near_far":
        if reference is None:
            raise ValueError("make_clusters: 'near_far' pairing needs the reference position")
        order = distance(reference, users, metric).argsort(dim=-1, stable=True)  # [B, U] near -> far
        a, b = order[:, :K], order[:, U - K :].flip(-1)
    else:
        raise ValueError(f"pairing: unknown scheme {scheme!r}")
    first, second = torch.minimum(a, b), torch.maximum(a, b)  # [B, K]
    partner = torch.arange(U, device=dev).repeat(B, 1)  # [B, U]
    partner.scatter_(1, first, second)
    partner.scatter_(1, second, first)
    is_first = torch.ones(B, U, dtype=torch.bool, device=dev)
    is_first.scatter_(1, second, False)
    pair = torch.zeros(B, U, dtype=torch.long, device=dev)
    k = torch.arange(K, device=dev).expand(B, K)
    pair.scatter_(1, first, k)
    pair.scatter_(1, second, k)
    return Clusters(first, second, partner, is_first, pair)


def user_shares(share: torch.Tensor, clusters: Clusters, num_users: int) -> torch.Tensor:
    """Per-user power shares alpha [B, U] from the pairs' first-user shares [B, K] (single users: 1).

    A gather and two selects (no scatter), so that a compiled step computes alpha inline where it is
    read instead of materialising it.
    """
    if share.shape[-1] == 0:  # a lone user: no pair to read
        return torch.ones(share.shape[0], num_users, dtype=share.dtype, device=share.device)
    s = share.gather(1, clusters.pair)  # [B, U]: each user's pair's first-user share
    alone = clusters.partner == torch.arange(num_users, device=share.device)
    return torch.where(alone, 1.0, torch.where(clusters.is_first, s, 1.0 - s))


def is_weak(snr: torch.Tensor, clusters: Clusters) -> torch.Tensor:
    """True [B, U] for the weak user of each pair: the smaller gain (on a tie, the second user)."""
    other = snr.gather(1, clusters.partner)  # [B, U]
    return torch.where(clusters.is_first, snr < other, snr <= other)


def spectral_efficiency(snr: torch.Tensor, alpha: torch.Tensor, clusters: Clusters) -> torch.Tensor:
    """Per-user SE in bit/s/Hz under SIC, [B, U].

    snr [B, U] is the full-power SNR P_T G g / sigma^2 of each user; alpha [B, U] the shares. The strong
    user decodes and removes the weak user's signal: SE_s = log2(1 + a_s X_s); the weak user sees the
    strong user's share as interference: SE_w = log2(1 + a_w X_w / (a_s X_w + 1)).
    """
    interference = torch.where(is_weak(snr, clusters), alpha.gather(1, clusters.partner) * snr, 0.0)
    return torch.log1p(alpha * snr / (interference + 1.0)) / LN2


def min_weak_share(snr_weak: torch.Tensor, rmin: float) -> torch.Tensor:
    """Smallest weak-user share meeting SE >= rmin: (2^r - 1) / 2^r (1 + 1 / X_w), in [0, 1].

    From log2((1 + X_w) / (1 + a_s X_w)) >= r with a_s = 1 - a_w; the sum SE of a pair grows with the
    strong user's share, so this is also the sum-rate-optimal split whenever the strong user still meets
    rmin (derivation in prosky.baselines.split).
    """
    if rmin == 0:  # no constraint: the weak user needs nothing (also for a zero gain)
        return torch.zeros_like(snr_weak)
    c = 1.0 - 2.0 ** (-rmin)
    return torch.clamp(c * (1.0 + 1.0 / snr_weak), max=1.0)
