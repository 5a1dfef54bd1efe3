"""An upper bound on the episode mean sum rate of any policy, and policies measured against it.

Reachability. Every step moves x, y and h by +-step (clamped to the area and [h_min, h_max]) and every
pair's first-user share by +-alpha_step (clamped to [0, 1]); the action table is the full product of
these signs, so each axis and each share walks independently. `reachable` computes the exact 1-D sets
after n moves (parity and clamping included). At fixed (x, y) every gain falls with h without changing
the strong/weak roles and every SE rises with its own gain, so descending at every step, which gives
the lowest reachable altitude max(h_min, h0 - n step_h) at every n at once, is optimal: h is solved.

Timing. Step t = 1..T computes its rates with the shares after t changes and, for timing 'pre_move'
(published code), the gains at the position after t - 1 moves; for 'post_move' (paper), after t moves.

Step values. V_t(x, y) = the best summed SE at (x, y, lowest h) over first-user shares in the set S_t
reachable after t changes (closed-form split restricted to S_t, `split.best_split`), counting only
shares that let every user meet rmin when some reachable (x, y, shares) does at step t (a
'constrained' step), and all shares otherwise.

The bound. A dynamic programme over the (x, y) lattice takes the exact maximum of sum_t V_t(p_t) over
all position trajectories the env allows (4 moves per step, clamped). It bounds the episode mean sum
SE of every policy that meets rmin at every constrained step: such a policy's step-t value is at most
V_t at its own position, and its positions form one of those trajectories. The only relaxation left
is the shares: V_t picks each step's best share in S_t, though a real share must move +-alpha_step
every step. `episode_upper_bound_unconstrained_gbps` (no rmin at any step) bounds every policy at all.
Should no trajectory meet rmin at every constrained step, the mean of the per-step maxima is used
(bound_method 'per_step', still a valid bound). The DP's argmax trajectory drives the constructive
`FollowPath` policy, run through the env, so the gap between bound and achievable is measured.
"""

from __future__ import annotations

import math
import time

import torch

from prosky.sim.actions import XY_SIGNS
from prosky.sim.metrics import sum_rate_gbps
from prosky.sim.scenario import Scenario

from .constructive import FollowPath, TowardTarget, run_policy
from .split import check_los, evaluate_positions, scenario_clusters
from .static import grid_positions, pick, static_optimum

DECIMALS = 10


def reachable(start: float, step: float, lo: float, hi: float, n: int) -> list[torch.Tensor]:
    """Exact sets of values after 0..n moves of +-step clamped to [lo, hi]: n + 1 sorted float64 tensors."""
    cur = {round(start, DECIMALS)}
    out = [torch.tensor(sorted(cur), dtype=torch.float64)]
    for _ in range(n):
        cur = {round(min(max(v + d, lo), hi), DECIMALS) for v in cur for d in (step, -step)}
        out.append(torch.tensor(sorted(cur), dtype=torch.float64))
    return out


def lowest_h(scn: Scenario, n: int) -> float:
    """The lowest altitude reachable after n moves."""
    return max(scn.h_min, scn.start[2] - n * scn.step_h)


def neighbours(lat: torch.Tensor, step: float, lo: float, hi: float) -> dict[int, torch.Tensor]:
    """sign -> index in lat [M] of clamp(v + sign * step) for every v in lat (-1 where off the lattice)."""
    out = {}
    for sign in (1, -1):
        nxt = torch.round((lat + sign * step).clamp(lo, hi) * 10**DECIMALS) / 10**DECIMALS  # [M]
        idx = torch.searchsorted(lat, nxt).clamp(max=lat.numel() - 1)
        out[sign] = torch.where((lat[idx] - nxt).abs() < 1e-9, idx, -1)
    return out


def predecessors(nb: dict[int, torch.Tensor]) -> torch.Tensor:
    """[M, L] indices i with nb[sign][i] == i' for each i' (padded with M, a -inf sentinel row)."""
    M = next(iter(nb.values())).numel()
    lists: list[list[int]] = [[] for _ in range(M)]
    for idx in nb.values():
        for i, j in enumerate(idx.tolist()):
            if j >= 0:
                lists[j].append(i)
    L = max(1, max(len(v) for v in lists))
    return torch.tensor([v + [M] * (L - len(v)) for v in lists], dtype=torch.long)


def _propagate(g: torch.Tensor, px: torch.Tensor, py: torch.Tensor) -> torch.Tensor:
    """One move of the DP: out[p'] = max over p and moves reaching p' of g[p]. [Mx, My] -> [Mx, My]."""
    # the axes move independently, so the max over the 4 moves separates into one max per axis
    pad = torch.full((1, g.shape[1]), -math.inf, dtype=g.dtype)
    g = torch.cat([g, pad])[px].amax(1)  # [Mx, Lx, My] -> [Mx, My]
    pad = torch.full((g.shape[0], 1), -math.inf, dtype=g.dtype)
    return torch.cat([g, pad], 1)[:, py].amax(2)  # [Mx, My, Ly] -> [Mx, My]


def _backtrack(hist: list[torch.Tensor], end: tuple[int, int], nx: dict, ny: dict) -> list[tuple[int, int]]:
    """Moves (dx, dy) of an optimal trajectory ending at lattice index end, from the DP's history."""
    moves, (i, j) = [], end
    for n in range(len(hist) - 1, 0, -1):
        prev, best = hist[n - 1], None
        for sx, sy in XY_SIGNS:
            ii, jj = (nx[sx] == i).nonzero()[:, 0], (ny[sy] == j).nonzero()[:, 0]
            if len(ii) and len(jj):
                sub = prev[ii][:, jj]
                k = int(sub.argmax())
                val = float(sub.flatten()[k])
                if best is None or val > best[0]:
                    best = (val, (sx, sy), int(ii[k // len(jj)]), int(jj[k % len(jj)]))
        moves.append(best[1])
        i, j = best[2], best[3]
    return moves[::-1]


def _dp(values: dict[int, torch.Tensor], start: tuple[int, int], n_max: int, shape: tuple[int, int],
        px: torch.Tensor, py: torch.Tensor) -> tuple[float, list[torch.Tensor]]:
    """max over trajectories of sum_n values[n][p_n]; returns (max, history [n_max + 1] of [Mx, My])."""
    g = torch.full(shape, -math.inf, dtype=torch.float64)
    g[start] = 0.0
    hist = []
    for n in range(n_max + 1):
        if n:
            g = _propagate(g, px, py)
        if n in values:
            g = g + values[n]
        hist.append(g)
    return float(g.max()), hist


def episode_upper_bound(scenario: Scenario, constructive: bool = True, trace: bool = False) -> dict:
    """Upper bound on any policy's episode mean sum rate, plus constructive policies measured in the env.

    Keys: episode_upper_bound_gbps, bound_method ('dp' or 'per_step'), per_step_bound_gbps (mean of the
    per-step maxima, looser), episode_upper_bound_unconstrained_gbps (no rmin: bounds every policy),
    steps_constrained, constructive_gbps (best measured), constructive (its summary and name),
    constructive_target_gbps, gap_gbps, static_optimum_gbps, position, alpha, feasible (static), target,
    num_steps, timing, wall_s; with trace, bound_trace_gbps [T] (per-step maxima) and
    constrained_trace [T] (whether step t is constrained).
    """
    s = scenario
    check_los(s)
    t0 = time.perf_counter()
    T = s.num_steps
    pre = s.timing == "pre_move"
    n_max = T - 1 if pre else T
    xs = reachable(s.start[0], s.step_xy, s.area_min, s.area_max, n_max)
    ys = reachable(s.start[1], s.step_xy, s.area_min, s.area_max, n_max)
    shares = reachable(s.alpha_init, s.alpha_step, 0.0, 1.0, T)
    lat_x, lat_y, lat_s = (torch.unique(torch.cat(v)) for v in (xs, ys, shares))
    nx = neighbours(lat_x, s.step_xy, s.area_min, s.area_max)
    ny = neighbours(lat_y, s.step_xy, s.area_min, s.area_max)
    shape = (lat_x.numel(), lat_y.numel())
    cl = scenario_clusters(s)
    cache: dict[tuple, tuple[torch.Tensor, torch.Tensor]] = {}
    vals, vals_free, B, Bf, con = {}, {}, [], [], []
    for t in range(1, T + 1):
        n = t - 1 if pre else t
        h = lowest_h(s, n)
        key = (h, shares[t].numpy().tobytes())
        if key not in cache:
            sp = evaluate_positions(s, grid_positions(lat_x, lat_y, h), cl, shares[t])
            cache[key] = (torch.where(sp.feasible, sp.total, -math.inf).reshape(shape),
                          sp.total_free.reshape(shape))
        vc, vf = cache[key]
        reach = torch.isin(lat_x, xs[n])[:, None] & torch.isin(lat_y, ys[n])[None, :]  # [Mx, My]
        vc, vf = torch.where(reach, vc, -math.inf), torch.where(reach, vf, -math.inf)
        ok = bool(torch.isfinite(vc).any())
        con.append(ok)
        vals[n], vals_free[n] = (vc if ok else vf), vf
        B.append(float(vals[n].max()))
        Bf.append(float(vf.max()))
    start = (int(torch.searchsorted(lat_x, xs[0][0])), int(torch.searchsorted(lat_y, ys[0][0])))
    px, py = predecessors(nx), predecessors(ny)
    best, hist = _dp(vals, start, n_max, shape, px, py)
    best_free, hist_free = _dp(vals_free, start, n_max, shape, px, py)
    method = "dp" if math.isfinite(best) else "per_step"
    if method == "dp":
        bound = best / T
    else:
        bound, hist = sum(B) / T, hist_free
    stat = static_optimum(s)
    out = {
        "algo": "oracle_episode",
        "episode_upper_bound_gbps": float(sum_rate_gbps(bound, s)), "bound_method": method,
        "per_step_bound_gbps": float(sum_rate_gbps(sum(B) / T, s)),
        "episode_upper_bound_unconstrained_gbps": float(sum_rate_gbps(best_free / T, s)),
        "steps_constrained": sum(con), "num_steps": T, "timing": s.timing,
        "static_optimum_gbps": stat["static_optimum_gbps"], "position": stat["position"],
        "alpha": stat["alpha"], "feasible": stat["feasible"],
    }
    if trace:
        out["bound_trace_gbps"] = [float(sum_rate_gbps(v, s)) for v in B]
        out["constrained_trace"] = con
    if constructive:
        strict = bool(stat["feasible"])  # greedy shares aim at rmin only where it is attainable at all
        end = int(hist[-1].argmax())
        moves = _backtrack(hist, (end // shape[1], end % shape[1]), nx, ny) + ([(1, 1)] if pre else [])
        path = run_policy(s, lambda env: FollowPath(env, moves, strict))
        sp = evaluate_positions(s, grid_positions(lat_x, lat_y, s.h_min), cl, lat_s)
        i = (pick(sp, True) or pick(sp, False))[0]
        target = (float(lat_x[i // shape[1]]), float(lat_y[i % shape[1]]))
        toward = run_policy(s, lambda env: TowardTarget(env, target, lat_s, strict))
        c = dict(path, policy="follow_dp_path") if path["sum_rate_gbps"] >= toward["sum_rate_gbps"] \
            else dict(toward, policy="toward_target")
        out.update(constructive_gbps=c["sum_rate_gbps"], constructive=c, target=list(target),
                   constructive_path_gbps=path["sum_rate_gbps"],
                   constructive_target_gbps=toward["sum_rate_gbps"],
                   gap_gbps=out["episode_upper_bound_gbps"] - c["sum_rate_gbps"])
    else:
        out.update(constructive_gbps=None, constructive=None, target=None, gap_gbps=None)
    out["wall_s"] = time.perf_counter() - t0
    return out
