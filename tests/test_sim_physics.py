"""Physics sanity: finite outputs at the extremes, the probabilistic LoS draw, the published SoA."""

from __future__ import annotations

import pytest
import torch

from prosky.sim import UavNomaEnv, presets, sum_rate_gbps
from prosky.sim.channel import expected_path_gain, max_path_gain, path_gain
from prosky.sim.noma import is_weak, make_clusters, min_weak_share, spectral_efficiency


def _run_finite(scn, B: int = 64, seed: int = 0, actions: list[int] | None = None) -> None:
    """A full episode of random (or given) actions; every obs, reward and SE must be finite."""
    env = UavNomaEnv(scn, num_envs=B, seed=seed)
    obs, _ = env.reset()
    assert torch.isfinite(obs).all()
    g = torch.Generator().manual_seed(seed)
    for t in range(scn.num_steps):
        a = (torch.full((B,), actions[t % len(actions)], dtype=torch.long) if actions
             else torch.randint(0, scn.num_actions, (B,), generator=g))
        obs, r, _, _, info = env.step(a)
        for name, v in (("obs", obs), ("reward", r), ("se", info["se"]), ("gain", info["gain"])):
            assert torch.isfinite(v).all(), f"{name} not finite at step {t}"
        assert (info["se"] >= 0).all()


@pytest.mark.parametrize("power_dbm", [-20.0, 0.0, 20.0, 50.0, 80.0])
@pytest.mark.parametrize("preset", ["reference_code", "paper"])
@pytest.mark.parametrize("los", ["always", "al_hourani"])
def test_finite_over_power_range(power_dbm: float, preset: str, los: str) -> None:
    _run_finite(presets.get(preset, power_dbm=power_dbm, rmin=0.5, los_model=los))


@pytest.mark.parametrize("preset", ["reference_code", "paper"])
def test_finite_with_infeasible_rmin(preset: str) -> None:
    scn = presets.get(preset, rmin=50.0)
    _run_finite(scn)
    env = UavNomaEnv(scn, 4)
    env.reset()
    _, r, _, _, info = env.step(torch.zeros(4, dtype=torch.long))
    # nobody meets rmin: only the w_u term (every user's SE, unsatisfied or all) is left
    torch.testing.assert_close(r, scn.w_u * info["se"].sum(-1))


@pytest.mark.parametrize("preset", ["reference_code", "paper"])
@pytest.mark.parametrize("los", ["always", "al_hourani"])
@pytest.mark.parametrize("power_dbm", [-20.0, 80.0])
def test_finite_straight_above_user_at_h_min(preset: str, los: str, power_dbm: float) -> None:
    base = presets.get(preset)
    ux, uy = base.users[0]
    scn = base.replace(start=(ux, uy, base.h_min), power_dbm=power_dbm, los_model=los)
    uav = torch.tensor([[ux, uy, scn.h_min]], dtype=torch.float64)
    users = torch.tensor([scn.users], dtype=torch.float64)
    g = path_gain(scn.replace(los_model="always"), uav, users)
    assert float(g[0, 0]) == pytest.approx(max_path_gain(scn), rel=1e-12)
    assert torch.isfinite(expected_path_gain(scn, uav, users)).all()
    # pre-move gains see the start exactly; the alternating down-(+1, +1) / down-(-1, -1) moves keep
    # h at h_min and come back over the user every other step
    half = scn.num_actions // 2
    _run_finite(scn, B=8, actions=[half + 0, half + 1])
    env = UavNomaEnv(scn, 1, dtype=torch.float64)
    env.reset()
    _, _, _, _, first = env.step(torch.tensor([half + 0]))
    _, _, _, _, second = env.step(torch.tensor([half + 1]))
    # the rates are taken straight above the user: before the first move under the published code's
    # timing, after the second (back over the user) under the paper's
    above = first if scn.timing == "pre_move" else second
    assert above["position"][0].tolist() == [ux, uy, scn.h_min]
    assert torch.isfinite(first["se"]).all() and torch.isfinite(second["se"]).all()


def test_al_hourani_draws_follow_the_env_generator() -> None:
    scn = presets.paper(los_model="al_hourani", rmin=0.5)

    def gains(seed: int, global_seed: int) -> torch.Tensor:
        torch.manual_seed(global_seed)  # the global RNG must not matter
        env = UavNomaEnv(scn, num_envs=32, seed=seed, dtype=torch.float64)
        env.reset()
        out = []
        g = torch.Generator().manual_seed(1)
        for _ in range(20):
            out.append(env.step(torch.randint(0, scn.num_actions, (32,), generator=g))[4]["gain"])
        return torch.stack(out)  # [T, B, U]

    a, b, c = gains(0, 0), gains(0, 123), gains(1, 0)
    assert torch.equal(a, b)
    assert not torch.equal(a, c)
    env = UavNomaEnv(scn, num_envs=4, seed=5)
    env.reset()
    first = env.step(torch.zeros(4, dtype=torch.long))[4]["gain"]
    env.reset(seed=5)
    assert torch.equal(first, env.step(torch.zeros(4, dtype=torch.long))[4]["gain"])


def test_al_hourani_mean_gain_matches_expected() -> None:
    scn = presets.paper(los_model="al_hourani")
    B = 20000
    env = UavNomaEnv(scn, num_envs=B, seed=7, dtype=torch.float64)
    env.reset()
    _, _, _, _, info = env.step(torch.full((B,), 3, dtype=torch.long))  # every env at the same position
    pos, g = info["position"][:1], info["gain"]  # [1, 3], [B, U]
    users = env.users[:1]
    mean = expected_path_gain(scn, pos, users)[0]  # [U]
    g_los = path_gain(scn.replace(los_model="always"), pos, users)[0]
    assert ((g == g_los) | (g < g_los)).all() and (g < g_los).any()  # NLoS draws happen, and are weaker
    spread = g.std(0) / B**0.5  # standard error of the mean [U]
    assert ((g.mean(0) - mean).abs() <= 5 * spread + 1e-30).all()
    torch.testing.assert_close(g.mean(0), mean, rtol=0.02, atol=0.0)


# published SoA (model-based) sum rate in Gbit/s at P_T = 20 dBm, against r
SOA_PUBLISHED = {0.0: 23.08, 0.5: 22.88, 1.0: 22.58, 1.5: 22.13, 2.0: 21.42, 2.5: 20.22}


@pytest.mark.parametrize("r", sorted(SOA_PUBLISHED))
def test_soa_position_gives_published_sum_rate(r: float) -> None:
    """The SoA point: integer-truncated centroid (39, 49) at h = 50; weak share = min_weak_share.

    At r = 0 all power goes to the strong users. Computed from the channel/NOMA functions, since every
    env step moves the UAV.
    """
    scn = presets.reference_code(rmin=r)
    users = torch.tensor([scn.users], dtype=torch.float64)  # [1, U, 2]
    cx, cy = (int(v) for v in users[0].mean(0).tolist())
    assert (cx, cy) == (39, 49)
    uav = torch.tensor([[cx, cy, 50.0]], dtype=torch.float64)
    snr = path_gain(scn, uav, users) * scn.snr_scale  # [1, U]
    clusters = make_clusters(users)
    weak = is_weak(snr, clusters)
    a_w = min_weak_share(snr, r)
    alpha = torch.where(weak, a_w, 1.0 - a_w.gather(1, clusters.partner))  # [1, U]
    if r == 0.0:
        assert alpha.tolist() == [[1.0, 0.0, 1.0, 0.0]]
    se = spectral_efficiency(snr, alpha, clusters)
    assert (se[weak] >= r - 1e-12).all()
    assert round(float(sum_rate_gbps(se.sum(), scn)), 2) == SOA_PUBLISHED[r]
