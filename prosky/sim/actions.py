"""The discrete action table: every action as a row of move and share-change signs."""

from __future__ import annotations

import torch

from ..errors import as_integer, check_count
from .scenario import MAX_USERS

#: Most two-user clusters the action table is built for: those of a Scenario's most users.
MAX_PAIRS = MAX_USERS // 2

#: (dx, dy) signs by j mod 4, in the published order.
XY_SIGNS = ((1, 1), (-1, -1), (-1, 1), (1, -1))


def num_actions(num_pairs: int) -> int:
    """8 * 2**K actions for K two-user clusters (K in [0, MAX_PAIRS])."""
    check_count("num_pairs", num_pairs, 0)
    if as_integer(num_pairs) > MAX_PAIRS:
        raise ValueError(f"num_pairs: must be at most {MAX_PAIRS} (the clusters of a scenario's most users, "
                         f"{MAX_USERS}; the table grows as 2^num_pairs), got {num_pairs!r}")
    return 8 * 2 ** int(num_pairs)


def action_table(num_pairs: int, dtype: torch.dtype = torch.float32, device="cpu") -> torch.Tensor:
    """[8 * 2**K, 3 + K] signs (+-1) of (dx, dy, dh, dshare_1 .. dshare_K) for each action index.

    Index i: dh = +1 if i < half (= 4 * 2**K) else -1; j = i mod half; (dx, dy) = XY_SIGNS[j mod 4];
    c = j // 4 and pair k's share goes down when bit K-1-k of c is set (first pair = most significant
    bit). For K = 2 this is the published 32-action table.
    """
    n = num_actions(num_pairs)
    K = int(num_pairs)
    half = n // 2
    i = torch.arange(n)
    j = i % half
    dh = torch.where(i < half, 1, -1)
    xy = torch.tensor(XY_SIGNS)[j % 4]  # [n, 2]
    c = j // 4
    bits = (c[:, None] >> torch.arange(K - 1, -1, -1)[None, :]) & 1  # [n, K]
    table = torch.cat([xy, dh[:, None], 1 - 2 * bits], dim=1)
    return table.to(dtype=dtype, device=device)
