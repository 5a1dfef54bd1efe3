"""SoA: the published model-based baseline (UAV hovering over the users' centroid, closed-form shares).

As in the published code: the UAV sits at the users' centroid (integer-truncated on the code's grid,
i.e. when scenario.distance == 'reference_code'; elsewhere the exact centroid, clamped into the area)
at a fixed altitude h = 50; in each two-user cluster the weak user (smaller gain) gets the smallest
share that meets rmin, a_w = min(1, (2^r - 1) / 2^r (1 + N / (P g_w))), and the strong user the rest;
a single-user cluster gets the whole power. The UAV does not move, so every step of an episode has
the same rates and the episode mean equals the per-step value.
"""

from __future__ import annotations

import math

import torch

from prosky.sim.metrics import energy_efficiency, sum_rate_gbps
from prosky.sim.noma import is_weak, min_weak_share, spectral_efficiency, user_shares
from prosky.sim.reward import reward
from prosky.sim.scenario import Scenario, check_scenario

from .split import FEAS_TOL, scenario_clusters, snr_at


def soa_position(scenario: Scenario, h: float = 50.0) -> tuple[float, float, float]:
    """The SoA hover point (x, y, h): users' centroid (truncated on the code's grid), h clamped."""
    check_scenario(scenario)
    if not isinstance(h, (int, float)) or isinstance(h, bool) or not math.isfinite(h):
        raise ValueError(f"h: must be a finite number of metres, got {h!r}")
    s = scenario
    xs, ys = zip(*s.users, strict=True)
    x, y = sum(xs) / len(xs), sum(ys) / len(ys)
    if s.distance == "reference_code":  # the published code takes int() of the mean
        x, y = float(math.trunc(x)), float(math.trunc(y))
    x = min(max(x, s.area_min), s.area_max)
    y = min(max(y, s.area_min), s.area_max)
    return x, y, float(min(max(h, s.h_min), s.h_max))


def soa(scenario: Scenario, h: float = 50.0) -> dict:
    """Evaluate the SoA baseline on `scenario`; returns a JSON-able dict of its (static) episode.

    Keys: sum_rate_gbps, se_bps_hz (summed SE), ee_gbit_per_joule, rates (per-user SE, bit/s/Hz),
    position [x, y, h], alpha (per-user shares), share (per-pair first-user share), feasible (every
    user meets rmin, up to 1e-9 bit/s/Hz), mean_reward (the scenario's reward of a step, so of the
    episode), steps_meeting_rmin (of the episode: all of them when feasible, else none), reward (the
    scenario's reward settings), algo. The weak users' closed-form share meets rmin with equality, which
    rounding can miss by an ulp; the reward counts a user within 1e-9 of rmin as meeting it, as
    ``feasible`` does (the env's reward, on SE that cannot land there, would not).
    """
    check_scenario(scenario)
    s = scenario
    pos = torch.tensor([soa_position(s, h)], dtype=torch.float64)  # [1, 3]
    snr = snr_at(s, pos)  # [1, U]
    cl = scenario_clusters(s)
    first_weak = is_weak(snr, cl).gather(1, cl.first)  # [1, K]
    need = min_weak_share(snr, s.rmin)  # [1, U] a_w* if that user were the weak one
    share = torch.where(first_weak, need.gather(1, cl.first), 1.0 - need.gather(1, cl.second))  # [1, K]
    alpha = user_shares(share, cl, s.num_users)  # [1, U]
    se = spectral_efficiency(snr, alpha, cl)[0]  # [U]
    total = float(se.sum())
    ok = se >= s.rmin - FEAS_TOL
    feasible = bool(ok.all())
    met = torch.where(ok, se.clamp(min=s.rmin), se)  # an ulp short counts as met
    step_reward = float(reward(met[None], s.rmin, s.w_r, s.w_s, s.w_u, s.reward)[0])
    rate = float(sum_rate_gbps(total, s))
    return {
        "algo": "soa",
        "sum_rate_gbps": rate,
        "se_bps_hz": total,
        "ee_gbit_per_joule": float(energy_efficiency(rate, s)),
        "rates": [float(v) for v in se],
        "position": [float(v) for v in pos[0]],
        "alpha": [float(v) for v in alpha[0]],
        "share": [float(v) for v in share[0]],
        "feasible": feasible,
        "mean_reward": step_reward,
        "steps_meeting_rmin": s.num_steps if feasible else 0,
        "reward": s.reward_settings,
    }
