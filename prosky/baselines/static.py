"""The exact static optimum: the best hover point (x, y, h) and power split under every constraint.

Maximise the summed SE over x, y in the area, h in [h_min, h_max] and the shares (in [0, 1], summing to
1 per pair) subject to SE_i >= rmin for every user. The split is closed-form for any position
(`prosky.baselines.split`), which leaves a search over (x, y, h):

* Altitude. At fixed (x, y) every distance grows with h (|dx| + |dy| + h, or sqrt(dx^2 + dy^2 + h^2)),
  and the users' order by distance does not depend on h (it is the order of their ground distances),
  so every gain falls with h while the strong/weak roles stay put. The best-split pair value
  r + log2(1 + (2^-r - (1 - 2^-r) / X_w) X_s) rises with both X_s and X_w, single users' log2(1 + X)
  rise, and feasibility only gets easier as gains grow. So h = h_min is optimal for every (x, y)
  (checked against brute force over h in the tests).
* 'grid' domain (the published code's positions, default when distance == 'reference_code'): x, y
  the integers in the area; exhaustive and vectorised (10^4 points for 0..99).
* 'continuous' domain (default otherwise): branch and bound over boxes of (x, y). A box's upper bound
  is the best-split value at the virtual gains g_i^max (each user's gain at the box point closest to
  it), valid because the value is non-decreasing in every gain and the feasible gain set is upward
  closed; a box whose virtual gains are infeasible holds no feasible point. Boxes are quartered until
  every open box's bound is within tol_gbps of the best feasible centre found, so the returned value
  v satisfies max - tol_gbps <= v <= max, and `upper_bound_gbps` is a certified bound on the max.

Shares in the env start at alpha_init and move by alpha_step (clamped to [0, 1]); the continuous split
is an upper bound on them. `grid_share_gbps` is the optimum with shares restricted to the env's share
lattice {k * alpha_step} (grid domain, when that lattice is regular).
"""

from __future__ import annotations

import math

import torch

from prosky.errors import as_float
from prosky.sim.channel import path_gain
from prosky.sim.metrics import energy_efficiency, sum_rate_gbps
from prosky.sim.noma import user_shares
from prosky.sim.scenario import Scenario

from .split import Split, best_split, check_los, evaluate_positions, expand, scenario_clusters, share_lattice

MAX_BOXES = 2_000_000
MAX_DEPTH = 40


def grid_axis(lo: float, hi: float) -> torch.Tensor:
    """The integers in [lo, hi], float64 [M]."""
    return torch.arange(math.ceil(lo), math.floor(hi) + 1, dtype=torch.float64)


def grid_positions(xs: torch.Tensor, ys: torch.Tensor, h: float) -> torch.Tensor:
    """Cartesian product of xs [M] and ys [M'] at altitude h, [M * M', 3] (x-major)."""
    gx, gy = torch.meshgrid(xs, ys, indexing="ij")  # [M, M']
    return torch.stack([gx.flatten(), gy.flatten(), torch.full((gx.numel(),), float(h), dtype=xs.dtype)], 1)


def pick(split: Split, constrained: bool = True) -> tuple[int, float] | None:
    """Index and summed SE of the best configuration (first on ties); None when none is feasible."""
    if constrained:
        if not split.feasible.any():
            return None
        vals = torch.where(split.feasible, split.total, -math.inf)  # [N]
    else:
        vals = split.total_free
    i = int(vals.argmax())
    return i, float(vals[i])


def _report(scn: Scenario, position: torch.Tensor, split: Split, i: int) -> dict:
    alpha = user_shares(split.share[i : i + 1], expand(scenario_clusters(scn), 1), scn.num_users)[0]
    total = float(split.total[i])
    rate = float(sum_rate_gbps(total, scn))
    return {
        "sum_rate_gbps": rate, "static_optimum_gbps": rate, "se_bps_hz": total,
        "ee_gbit_per_joule": float(energy_efficiency(rate, scn)),
        "rates": [float(v) for v in split.se[i]], "position": [float(v) for v in position],
        "alpha": [float(v) for v in alpha], "share": [float(v) for v in split.share[i]],
    }


def _box_upper(scn: Scenario, boxes: torch.Tensor, h: float, cl, users: torch.Tensor) -> Split:
    """best_split at each box's virtual gains: user i's gain at the box point closest to it."""
    lo, hi = boxes[:, None, 0::2], boxes[:, None, 1::2]  # [N, 1, 2] (x, y) lows and highs
    near = torch.minimum(torch.maximum(users[None], lo), hi)  # [N, U, 2] closest box point per user
    uav = torch.cat([near, torch.full_like(near[..., :1], h)], -1)  # [N, U, 3]
    g = path_gain(scn, uav, users[None, :, None, :])[..., 0]  # [N, U]: user i seen from its own point
    return best_split(g * scn.snr_scale, expand(cl, boxes.shape[0]), scn.rmin)


def _branch_and_bound(scn: Scenario, tol_gbps: float) -> dict:
    """Continuous (x, y) search at h = h_min; returns the best centre and the certified bound."""
    h = scn.h_min
    cl = scenario_clusters(scn)
    users = torch.tensor(scn.users, dtype=torch.float64)  # [U, 2]
    tol_se = tol_gbps * 1e9 / scn.bandwidth_hz
    boxes = torch.tensor([[scn.area_min, scn.area_max, scn.area_min, scn.area_max]], dtype=torch.float64)
    best_val, best = -math.inf, None
    # seed the incumbent with the users' own positions and the integer lattice's best point
    seeds = torch.cat([grid_positions(grid_axis(scn.area_min, scn.area_max),
                                      grid_axis(scn.area_min, scn.area_max), h),
                       torch.cat([users, torch.full((len(users), 1), h, dtype=torch.float64)], 1)])
    bound, depth = math.inf, 0
    for depth in range(MAX_DEPTH + 1):
        centres = torch.stack([(boxes[:, 0] + boxes[:, 1]) / 2, (boxes[:, 2] + boxes[:, 3]) / 2,
                               torch.full((boxes.shape[0],), h, dtype=torch.float64)], 1)  # [N, 3]
        cand = torch.cat([centres, seeds]) if depth == 0 else centres
        sp = evaluate_positions(scn, cand, cl)
        got = pick(sp)
        if got is not None and got[1] > best_val:
            best_val, best = got[1], (cand[got[0]], sp, got[0])
        ub = _box_upper(scn, boxes, h, cl, users)
        ubv = torch.where(ub.feasible, ub.total, -math.inf)  # [N]
        bound = max(best_val, float(ubv.max()))
        keep = ubv > best_val + tol_se
        if not keep.any() or 4 * int(keep.sum()) > MAX_BOXES:
            break
        b = boxes[keep]
        xm, ym = (b[:, 0] + b[:, 1]) / 2, (b[:, 2] + b[:, 3]) / 2
        x0, x1, y0, y1 = b.unbind(1)  # [N'] each
        boxes = torch.cat([torch.stack(q, 1) for q in ((x0, xm, y0, ym), (xm, x1, y0, ym),
                                                       (x0, xm, ym, y1), (xm, x1, ym, y1))])  # [4 N', 4]
    converged = bound <= best_val + tol_se
    return {"best": best, "bound_se": bound, "converged": converged, "depth": depth}


def static_optimum(scenario: Scenario, domain: str | None = None, tol_gbps: float = 1e-3) -> dict:
    """The best static (x, y, h) and split meeting every constraint; see the module docstring.

    domain: 'grid' (integer x, y; default when distance == 'reference_code') or 'continuous'.
    Keys: feasible, sum_rate_gbps = static_optimum_gbps (None when infeasible, with a reason),
    se_bps_hz, ee_gbit_per_joule, rates, position, alpha, share, domain, tolerance_gbps,
    upper_bound_gbps (certified bound on the max), grid_share_gbps (shares on the env's lattice; grid
    domain only, else None), unconstrained_gbps (no rmin: the weak users get nothing).
    """
    s = scenario
    tol = as_float(tol_gbps)  # (a float: a numpy scalar would reach the JSON of the result as one)
    if tol is None or not math.isfinite(tol) or tol <= 0:
        raise ValueError(f"tol_gbps: must be a finite number > 0 (the gap, Gbit/s, within which the "
                         f"continuous search stops), got {tol_gbps!r}")
    tol_gbps = tol
    check_los(s)
    domain = domain or ("grid" if s.distance == "reference_code" else "continuous")
    if domain not in ("grid", "continuous"):
        raise ValueError(f"domain: must be 'grid' or 'continuous', got {domain!r}")
    out: dict = {"algo": "oracle_static", "domain": domain, "grid_share_gbps": None}
    if domain == "grid":
        pos = grid_positions(grid_axis(s.area_min, s.area_max), grid_axis(s.area_min, s.area_max), s.h_min)
        sp = evaluate_positions(s, pos)
        got = pick(sp)
        out.update(tolerance_gbps=0.0, unconstrained_gbps=float(sum_rate_gbps(pick(sp, False)[1], s)))
        lattice = share_lattice(s)
        if lattice is not None:
            gsp = evaluate_positions(s, pos, share_grid=lattice)
            ggot = pick(gsp)
            if ggot is not None:
                out["grid_share_gbps"] = float(sum_rate_gbps(ggot[1], s))
                out["grid_share_position"] = [float(v) for v in pos[ggot[0]]]
                out["grid_share_alpha_first"] = [float(v) for v in gsp.share[ggot[0]]]
        if got is not None:
            out.update(_report(s, pos[got[0]], sp, got[0]), feasible=True,
                       upper_bound_gbps=float(sum_rate_gbps(got[1], s)))
            return out
    else:
        bb = _branch_and_bound(s, tol_gbps)
        free = _branch_and_bound(s.replace(rmin=0.0), tol_gbps)
        out.update(tolerance_gbps=tol_gbps, depth=bb["depth"], converged=bb["converged"],
                   unconstrained_gbps=float(sum_rate_gbps(free["best"][1].total[free["best"][2]], s)),
                   upper_bound_gbps=(float(sum_rate_gbps(bb["bound_se"], s))
                                     if math.isfinite(bb["bound_se"]) else None))
        if bb["best"] is not None:
            position, sp, i = bb["best"]
            out.update(_report(s, position, sp, i), feasible=True)
            return out
    out.update(feasible=False, sum_rate_gbps=None, static_optimum_gbps=None, se_bps_hz=None,
               ee_gbit_per_joule=None, rates=None, position=None, alpha=None, share=None,
               reason=f"no UAV position in the {domain} domain lets every user reach rmin = {s.rmin} bit/s/Hz"
                      + ("" if domain == "grid" or out.get("upper_bound_gbps") is None
                         else " (not certified: the search stopped before excluding every box)"))
    return out
