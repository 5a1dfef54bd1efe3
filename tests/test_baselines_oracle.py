"""The oracle: closed-form split, static optimum, episode bound and constructive policy."""

from __future__ import annotations

import json
import math

import pytest
import torch

from prosky.baselines.episode import episode_upper_bound, reachable
from prosky.baselines.oracle import evaluate
from prosky.baselines.soa import soa
from prosky.baselines.split import best_split, evaluate_positions, snr_at
from prosky.baselines.static import static_optimum
from prosky.sim import Scenario, UavNomaEnv, presets, rollout
from prosky.sim.noma import make_clusters, spectral_efficiency, user_shares

pytestmark = pytest.mark.usefixtures("one_thread")


def _pair_clusters(n: int):
    return make_clusters(torch.zeros(n, 2, 2, dtype=torch.float64))  # users 0 and 1 paired


def _brute_pair(snr: torch.Tensor, rmin: torch.Tensor, shares: torch.Tensor):
    """Best summed SE of each pair snr [N, 2] over first-user shares [M]: (con [N], free [N])."""
    N, M = snr.shape[0], shares.numel()
    cl = _pair_clusters(N * M)
    s = snr[:, None, :].expand(N, M, 2).reshape(-1, 2)
    a = shares[None, :, None].expand(N, M, 1).reshape(-1, 1)
    se = spectral_efficiency(s, user_shares(a, cl, 2), cl).reshape(N, M, 2)
    tot = se.sum(-1)  # [N, M]
    ok = (se >= rmin[:, None, None]).all(-1)
    return torch.where(ok, tot, -math.inf).amax(1), tot.amax(1)


def test_closed_form_split_against_brute_force() -> None:
    g = torch.Generator().manual_seed(0)
    N = 120
    snr = 10.0 ** (torch.rand(N, 2, generator=g, dtype=torch.float64) * 5 - 1)  # 0.1 .. 1e4
    rmin = torch.rand(N, generator=g, dtype=torch.float64) * 4
    shares = torch.linspace(0, 1, 10001, dtype=torch.float64)
    con_b, free_b = _brute_pair(snr, rmin, shares)
    for i in range(N):  # rmin is a float per call
        sp = best_split(snr[i : i + 1], _pair_clusters(1), float(rmin[i]))
        if math.isfinite(con_b[i]):
            assert sp.feasible[0]
            assert float(sp.total[0]) >= float(con_b[i]) - 1e-9
            assert float(sp.total[0]) - float(con_b[i]) < 2e-3  # the brute grid's resolution
        if sp.feasible[0]:  # closed form is feasible: brute force can only be worse
            assert float(sp.total[0]) >= float(con_b[i]) - 1e-9
        assert float(sp.total_free[0]) == pytest.approx(float(free_b[i]), abs=1e-12)
    # on the env's 0.01 share lattice the closed form is exact
    lattice = torch.arange(101, dtype=torch.float64) / 100
    con_l, _ = _brute_pair(snr, rmin, lattice)
    for i in range(N):
        sp = best_split(snr[i : i + 1], _pair_clusters(1), float(rmin[i]), lattice)
        assert bool(sp.feasible[0]) == math.isfinite(con_l[i])
        if sp.feasible[0]:
            assert float(sp.total[0]) == pytest.approx(float(con_l[i]), abs=1e-12)


def _small_grid_scenario(rmin: float) -> Scenario:
    return presets.reference_code(users=((2.0, 3.0), (11.0, 9.0), (6.0, 1.0)), area_max=12.0,
                                  start=(6.0, 6.0, 20.0), rmin=rmin)


@pytest.mark.parametrize("rmin", [0.0, 1.5, 3.0])
def test_grid_oracle_against_brute_force(rmin: float) -> None:
    scn = _small_grid_scenario(rmin)
    xs = torch.arange(13, dtype=torch.float64)
    gx, gy, gh = torch.meshgrid(xs, xs, torch.arange(10, 26, dtype=torch.float64), indexing="ij")
    pos = torch.stack([gx.flatten(), gy.flatten(), gh.flatten()], 1)  # [P, 3]
    shares = torch.linspace(0, 1, 1001, dtype=torch.float64)
    P, M = pos.shape[0], shares.numel()
    x = snr_at(scn, pos)  # [P, 3]
    cl = make_clusters(torch.tensor(scn.users, dtype=torch.float64)[None].expand(P * M, 3, 2))
    s = x[:, None].expand(P, M, 3).reshape(-1, 3)
    a = shares[None, :, None].expand(P, M, 1).reshape(-1, 1)
    se = spectral_efficiency(s, user_shares(a, cl, 3), cl).reshape(P, M, 3)
    tot = torch.where((se >= rmin).all(-1), se.sum(-1), -math.inf).amax(1)  # [P]
    out = static_optimum(scn)
    brute = float(tot.max())
    if not math.isfinite(brute):
        assert not out["feasible"]
        return
    assert out["feasible"]
    assert out["se_bps_hz"] >= brute - 1e-9 and out["se_bps_hz"] - brute < 2e-3
    # h = h_min is optimal at every (x, y)
    per_h = tot.reshape(13, 13, 16)
    assert torch.all(per_h[..., 0] >= per_h.amax(-1) - 1e-12)
    assert out["position"][2] == 10.0


def test_the_tolerance_is_checked_by_name() -> None:
    for bad in (float("nan"), float("inf"), 0.0, -1e-3, True, "0.1", 10**400):
        with pytest.raises(ValueError, match="tol_gbps: must be a finite number > 0"):
            static_optimum(presets.reference_code(), tol_gbps=bad)
    import numpy as np

    out = static_optimum(presets.reference_code(), tol_gbps=np.float32(1e-2))  # a numpy number: a float
    assert type(out["tolerance_gbps"]) is float and json.loads(json.dumps(out))["feasible"]


def test_continuous_optimum_within_tolerance() -> None:
    scn = presets.paper(rmin=1.0)
    out = static_optimum(scn, tol_gbps=1e-3)
    assert out["feasible"] and out["domain"] == "continuous"
    x0, y0, _ = out["position"]
    fine = torch.linspace(-1.0, 1.0, 201, dtype=torch.float64)
    gx, gy = torch.meshgrid(fine + x0, fine + y0, indexing="ij")
    coarse = torch.linspace(-50, 50, 401, dtype=torch.float64)
    cx, cy = torch.meshgrid(coarse, coarse, indexing="ij")
    xy = torch.cat([torch.stack([gx.flatten(), gy.flatten()], 1),
                    torch.stack([cx.flatten(), cy.flatten()], 1)])  # [N, 2]
    pos = torch.cat([xy, torch.full((xy.shape[0], 1), 10.0, dtype=torch.float64)], 1)
    sp = evaluate_positions(scn, pos)
    grid_best = float(torch.where(sp.feasible, sp.total, -math.inf).max()) * 2.0  # Gbit/s
    assert out["static_optimum_gbps"] >= grid_best - 1e-3
    assert out["upper_bound_gbps"] >= grid_best - 1e-9
    assert out["upper_bound_gbps"] - out["static_optimum_gbps"] <= 1e-3


@pytest.fixture(scope="module")
def results() -> dict:
    cases = {"ref0": presets.reference_code(rmin=0.0), "ref25": presets.reference_code(rmin=2.5),
             "paper0": presets.paper(rmin=0.0)}
    return {k: (scn, evaluate(scn), soa(scn)) for k, scn in cases.items()}


@pytest.mark.parametrize("case", ["ref0", "ref25", "paper0"])
def test_bound_ordering(results, case: str) -> None:
    scn, o, s = results[case]
    assert o["feasible"] and o["constructive"]["steps_meeting_rmin"] >= o["steps_constrained"] - 2
    assert o["static_optimum_gbps"] >= s["sum_rate_gbps"]
    assert o["unconstrained_gbps"] >= o["static_optimum_gbps"]
    assert o["static_optimum_gbps"] >= o["episode_upper_bound_gbps"]
    assert o["per_step_bound_gbps"] >= o["episode_upper_bound_gbps"] - 1e-9
    assert o["episode_upper_bound_unconstrained_gbps"] >= o["episode_upper_bound_gbps"] - 1e-9
    assert o["episode_upper_bound_gbps"] >= o["constructive_gbps"] - 1e-9
    assert o["constructive_gbps"] >= s["sum_rate_gbps"]
    assert o["gap_gbps"] <= 0.01 * o["episode_upper_bound_gbps"]
    # random policies through the env never beat the bounds
    env = UavNomaEnv(scn, num_envs=64, dtype=torch.float64, seed=1)
    gen = torch.Generator().manual_seed(2)
    res = rollout(env, lambda obs, t: torch.randint(0, env.num_actions, (64,), generator=gen))
    best_random = float(res.sum_rate_gbps.max())
    assert best_random <= o["episode_upper_bound_unconstrained_gbps"]
    assert best_random <= o["episode_upper_bound_gbps"] and best_random <= o["static_optimum_gbps"]


def test_published_scenario_gaps(results) -> None:
    assert results["ref0"][1]["gap_gbps"] < 0.01
    assert results["paper0"][1]["gap_gbps"] < 0.01
    assert results["ref0"][1]["grid_share_gbps"] == pytest.approx(results["ref0"][1]["static_optimum_gbps"])


def _all_sequences(env: UavNomaEnv, T: int) -> torch.Tensor:
    A = env.num_actions
    idx = torch.arange(A**T)
    return torch.stack([(idx // A**t) % A for t in range(T)])  # [T, A^T]


@pytest.mark.parametrize("timing", ["pre_move", "post_move"])
@pytest.mark.parametrize("users,rmin", [(((1.0, 5.0),), 0.0), (((1.0, 5.0), (6.0, 0.0)), 2.0)])
def test_episode_bound_against_every_action_sequence(timing: str, users, rmin: float) -> None:
    scn = presets.reference_code(users=users, area_max=6.0, start=(3.0, 3.0, 12.0), num_steps=4,
                                 alpha_step=0.1, timing=timing, rmin=rmin, power_dbm=0.0)
    ep = episode_upper_bound(scn, constructive=True, trace=True)
    env0 = UavNomaEnv(scn, num_envs=1, dtype=torch.float64)
    seqs = _all_sequences(env0, scn.num_steps)  # [T, S]
    env = UavNomaEnv(scn, num_envs=seqs.shape[1], dtype=torch.float64)
    res = rollout(env, lambda obs, t: seqs[t], record=True)
    rate = res.sum_rate_gbps  # [S]
    assert float(rate.max()) <= ep["episode_upper_bound_unconstrained_gbps"] + 1e-9
    con = torch.tensor(ep["constrained_trace"])  # [T]
    ok = ((res.se_trace >= rmin).all(-1) | ~con[:, None]).all(0)  # meets rmin at every constrained step
    assert float(rate[ok].max()) <= ep["episode_upper_bound_gbps"] + 1e-9
    assert ep["constructive_gbps"] <= float(rate.max()) + 1e-9
    if len(users) == 1:  # no shares to relax: the DP bound is exact
        assert ep["episode_upper_bound_gbps"] == pytest.approx(float(rate.max()), abs=1e-9)


def test_reachable_sets() -> None:
    sets = reachable(1.0, 1.0, 0.0, 3.0, 3)
    assert [s.tolist() for s in sets] == [[1.0], [0.0, 2.0], [0.0, 1.0, 3.0], [0.0, 1.0, 2.0, 3.0]]


def test_infeasible_reported() -> None:
    out = static_optimum(presets.reference_code(rmin=5.0))
    assert out["feasible"] is False and out["sum_rate_gbps"] is None and "rmin" in out["reason"]
    out = static_optimum(presets.paper(rmin=8.0))
    assert out["feasible"] is False and out["static_optimum_gbps"] is None
    assert "not certified" not in out["reason"]
    ep = episode_upper_bound(presets.reference_code(rmin=5.0, num_steps=20), constructive=False)
    assert ep["feasible"] is False and ep["steps_constrained"] == 0
    assert ep["episode_upper_bound_gbps"] == pytest.approx(ep["episode_upper_bound_unconstrained_gbps"])


@pytest.mark.parametrize("p", [-20.0, 0.0, 35.0, 80.0])
@pytest.mark.parametrize("preset", ["reference_code", "paper"])
def test_no_nan_over_power(preset: str, p: float) -> None:
    for r in (0.0, 1.0):
        out = static_optimum(presets.get(preset, power_dbm=p, rmin=r))
        if out["feasible"]:
            assert all(math.isfinite(v) for v in (out["sum_rate_gbps"], *out["rates"], *out["alpha"]))
        else:
            assert out["sum_rate_gbps"] is None and out["reason"]
    ep = episode_upper_bound(presets.get(preset, power_dbm=p, rmin=0.5, num_steps=12))
    for k in ("episode_upper_bound_gbps", "episode_upper_bound_unconstrained_gbps", "constructive_gbps"):
        assert math.isfinite(ep[k])


def test_al_hourani_not_implemented() -> None:
    with pytest.raises(NotImplementedError, match="al_hourani"):
        static_optimum(presets.paper(los_model="al_hourani"))
    with pytest.raises(NotImplementedError, match="al_hourani"):
        episode_upper_bound(presets.paper(los_model="al_hourani"))
