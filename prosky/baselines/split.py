"""The closed-form best NOMA power split of every cluster, for given UAV positions.

Derivation (pair with full-power SNRs X_s >= X_w, strong share a_s, weak share a_w = 1 - a_s):

    S(a_s) = log2(1 + a_s X_s) + log2((1 + X_w) / (1 + a_s X_w))          (SIC rates, noma.py)
    dS/da_s = [X_s / (1 + a_s X_s) - X_w / (1 + a_s X_w)] / ln 2
            = (X_s - X_w) / ((1 + a_s X_s)(1 + a_s X_w) ln 2) >= 0,

so the pair's sum SE never decreases as power moves to the strong user. The weak user's SE
log2((1 + X_w) / (1 + a_s X_w)) decreases in a_s, and meets rmin = r iff
a_w >= a_w* = (1 - 2^-r)(1 + 1/X_w) (`noma.min_weak_share`; a_w* <= 1 iff X_w >= 2^r - 1). The strong
user's SE increases in a_s. Hence the best split under "both meet r" is a_w = a_w*: any larger a_w
lowers S, any smaller one breaks the weak user's constraint; and the pair is feasible iff the strong
user's remainder meets r, log2(1 + (1 - a_w*) X_s) >= r (the remainder is the most it can get). On a
discrete share set the same argument picks the smallest allowed a_w >= a_w*. Clusters do not
interact (own power resource), so the per-cluster optimum is the joint one. The pair value with
the best split is non-decreasing in each user's gain, also across a swap of the strong/weak roles,
and the feasible gain set is upward closed: the oracle's position search relies on both.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch

from prosky.sim.channel import path_gain
from prosky.sim.noma import Clusters, is_weak, make_clusters, min_weak_share, spectral_efficiency, user_shares
from prosky.sim.scenario import Scenario, check_scenario

#: A user counts as meeting rmin when SE >= rmin - FEAS_TOL (the best split meets it with equality).
FEAS_TOL = 1e-9
#: Slack when looking up the smallest allowed share >= a_w* (relaxes, so bounds stay bounds).
SHARE_TOL = 1e-12


@dataclass(frozen=True)
class Split:
    """Best shares for N configurations: constrained (every user meets rmin where it can) and free.

    share [N, K] first-user share of each pair; se [N, U]; feasible [N] (every user meets rmin);
    total [N] summed SE; share_free, se_free, total_free: the same with no rmin (weak share minimal).
    """

    share: torch.Tensor
    se: torch.Tensor
    feasible: torch.Tensor
    total: torch.Tensor
    share_free: torch.Tensor
    se_free: torch.Tensor
    total_free: torch.Tensor


def scenario_clusters(scn: Scenario, dtype: torch.dtype = torch.float64) -> Clusters:
    """The scenario's clusters [1, K], paired exactly as the env pairs them (reference: the start)."""
    users = torch.tensor(scn.users, dtype=dtype)[None]  # [1, U, 2]
    start = torch.tensor(scn.start, dtype=dtype)[None]  # [1, 3]
    return make_clusters(users, scn.pairing, start, scn.distance)


def expand(cl: Clusters, n: int) -> Clusters:
    """Clusters of one layout repeated for n configurations ([1, .] -> [n, .])."""
    return Clusters(*(getattr(cl, f.name).expand(n, -1) for f in dataclasses.fields(cl)))


def check_los(scn: Scenario) -> None:
    """Raise NotImplementedError unless every link is LoS (the oracle's gains are deterministic); a
    TypeError unless ``scn`` is a Scenario."""
    check_scenario(scn)
    if scn.los_model != "always":
        raise NotImplementedError(
            f"los_model={scn.los_model!r}: the oracle and SoA need deterministic gains; the random "
            "Al-Hourani LoS draw makes the optimum a stochastic programme, which is not implemented")


def snr_at(scn: Scenario, pos: torch.Tensor) -> torch.Tensor:
    """Full-power SNR P_T G g / sigma^2 of every user from UAV positions pos [N, 3] -> [N, U]."""
    check_los(scn)
    users = torch.tensor(scn.users, dtype=pos.dtype)  # [U, 2]
    return path_gain(scn, pos, users) * scn.snr_scale


def _smallest_at_least(allowed: torch.Tensor, need: torch.Tensor) -> torch.Tensor:
    """Smallest entry of sorted allowed [M] >= need [...] (the largest entry where none is)."""
    idx = torch.searchsorted(allowed, (need - SHARE_TOL).contiguous())
    return allowed[idx.clamp(max=allowed.numel() - 1)]


def best_split(snr: torch.Tensor, clusters: Clusters, rmin: float,
               share_grid: torch.Tensor | None = None) -> Split:
    """Best per-pair shares for SNRs snr [N, U] (clusters [N, .]); share_grid: allowed first-user shares.

    share_grid None means any share in [0, 1]; otherwise a sorted 1-D tensor of the first user's
    reachable shares (the second user's is 1 minus it).
    """
    weak = is_weak(snr, clusters)  # [N, U]
    first_weak = weak.gather(1, clusters.first)  # [N, K]
    weak_idx = torch.where(first_weak, clusters.first, clusters.second)  # [N, K]
    need = min_weak_share(snr.gather(1, weak_idx), rmin)  # [N, K] a_w*
    if share_grid is None:
        w_con, w_free = need, torch.zeros_like(need)
    else:
        grid = share_grid.to(snr.dtype)  # [M]
        grid_second = (1.0 - grid).flip(0)  # weak share set when the second user is weak, ascending
        w_con = torch.where(first_weak, _smallest_at_least(grid, need), _smallest_at_least(grid_second, need))
        w_free = torch.where(first_weak, grid[0], grid_second[0]).expand_as(need)
    U = snr.shape[1]
    out = []
    for w in (w_con, w_free):
        share = torch.where(first_weak, w, 1.0 - w)  # [N, K] first user's share
        se = spectral_efficiency(snr, user_shares(share, clusters, U), clusters)  # [N, U]
        out.append((share, se))
    (share, se), (share_f, se_f) = out
    feasible = (se >= rmin - FEAS_TOL).all(-1)  # [N]
    return Split(share, se, feasible, se.sum(-1), share_f, se_f, se_f.sum(-1))


def evaluate_positions(scn: Scenario, pos: torch.Tensor, clusters: Clusters | None = None,
                       share_grid: torch.Tensor | None = None) -> Split:
    """`best_split` at UAV positions pos [N, 3] of scenario scn."""
    cl = scenario_clusters(scn, pos.dtype) if clusters is None else clusters
    return best_split(snr_at(scn, pos), expand(cl, pos.shape[0]), scn.rmin, share_grid)


def share_lattice(scn: Scenario) -> torch.Tensor | None:
    """All first-user shares the env can reach, sorted, when they form the lattice {k * alpha_step}.

    That holds when alpha_init and 1 are whole multiples of alpha_step (0.5 and 0.01 in both presets);
    None otherwise (or when alpha_step is 0).
    """
    st = scn.alpha_step
    if st <= 0:
        return None
    n, m = 1.0 / st, scn.alpha_init / st
    if abs(n - round(n)) > 1e-9 or abs(m - round(m)) > 1e-9:
        return None
    return torch.arange(round(n) + 1, dtype=torch.float64) / round(n)
