"""UavNomaEnv contracts: shapes, dtypes, episode boundaries, the action table and input validation."""

from __future__ import annotations

import json
import math
import random

import pytest
import torch

from prosky.sim import Scenario, UavNomaEnv, action_table, num_actions, obs_dim, presets, rollout
from prosky.sim.actions import XY_SIGNS


# ---- shapes, dtypes, episode boundaries -----------------------------------------------------------
@pytest.mark.parametrize("B", [1, 7, 1000])
@pytest.mark.parametrize("preset", ["reference_code", "paper"])
def test_shapes_dtypes_and_truncation(B: int, preset: str) -> None:
    scn = presets.get(preset, num_steps=50)
    env = UavNomaEnv(scn, num_envs=B)
    U, A = scn.num_users, scn.num_actions
    obs, info = env.reset()
    assert obs.shape == (B, obs_dim(scn)) == (B, env.obs_dim) and obs.dtype == torch.float32
    assert info["position"].shape == (B, 3) and info["alpha"].shape == (B, U)
    g = torch.Generator().manual_seed(B)
    for t in range(scn.num_steps):
        obs, r, term, trunc, info = env.step(torch.randint(0, A, (B,), generator=g))
        assert obs.shape == (B, env.obs_dim) and obs.dtype == torch.float32
        assert r.shape == (B,) and r.dtype == torch.float32
        assert term.shape == trunc.shape == (B,) and term.dtype == trunc.dtype == torch.bool
        assert info["se"].shape == (B, U) and info["se"].dtype == torch.float32
        assert info["position"].shape == (B, 3) and info["alpha"].shape == (B, U)
        assert not term.any()
        assert bool(trunc.all()) if t == scn.num_steps - 1 else not trunc.any()
        assert info["t"] == t + 1
    with pytest.raises(RuntimeError, match="reset"):
        env.step(torch.zeros(B, dtype=torch.long))
    env.reset()  # a new episode may start
    env.step(torch.zeros(B, dtype=torch.long))


@pytest.mark.parametrize("preset", ["reference_code", "paper"])
def test_info_tensors_are_copies_not_the_env_state(preset: str) -> None:
    """Editing reset's or step's info in place does not move the simulation (post_move's position is the
    state's own tensor)."""
    scn = getattr(presets, preset)(num_steps=4)
    a, b = UavNomaEnv(scn, num_envs=2, seed=0), UavNomaEnv(scn, num_envs=2, seed=0)
    act = torch.tensor([3, 17])
    for env in (a, b):
        _, info = env.reset()
        if env is a:
            info["position"].add_(7.0), info["alpha"].mul_(0.0)
        _, _, _, _, info = env.step(act)
        if env is a:
            info["position"].add_(7.0), info["alpha"].mul_(0.0)
    ra, rb = a.step(act)[1], b.step(act)[1]
    assert torch.equal(ra, rb)
    assert torch.equal(a.pos, b.pos)


def test_seeds_are_checked_at_reset_as_at_construction() -> None:
    import numpy as np

    env = UavNomaEnv(presets.reference_code(num_steps=2), num_envs=2, seed=np.int64(1))
    for bad in (1.7, -1, "a", True):
        with pytest.raises(ValueError, match="seed: must be None or an integer"):
            env.reset(seed=bad)
    env.reset(seed=np.int64(2))
    env = UavNomaEnv(presets.reference_code(), num_envs=np.int64(2))
    assert env.num_envs == 2 and type(env.num_envs) is int
    for bad in (torch.tensor([2]), np.array(2), 2.0):
        with pytest.raises(ValueError, match="num_envs: must be an integer"):
            UavNomaEnv(presets.reference_code(), num_envs=bad)
    scn = presets.reference_code(num_steps=np.int64(5))  # stored as an int: the champion's JSON takes it
    assert type(scn.num_steps) is int and json.loads(json.dumps(scn.to_dict()))["num_steps"] == 5
    scn = presets.reference_code(power_dbm=np.float32(20), rmin=np.float64(1.5), h_max=np.int64(90))
    assert (type(scn.power_dbm), type(scn.rmin), type(scn.h_max)) == (float, float, float)
    assert json.loads(json.dumps(scn.to_dict()))["rmin"] == 1.5
    for bad in (float("nan"), "90", True, 1.0, 10**400):  # (an int past float's range: no number here)
        with pytest.raises(ValueError, match="h_max: must be a number > h_min"):
            presets.reference_code(h_max=bad)
    for name in ("power_dbm", "area_max", "rmin"):
        with pytest.raises(ValueError, match=f"{name}: must be a finite number, got 1000"):
            presets.reference_code(**{name: 10**400})
    # a random layout is reproducible: its seed is an integer, not None (a new draw each call)
    for bad in (None, 1.5, "abc", -1):
        with pytest.raises(ValueError, match="seed: must be an integer in"):
            presets.random_layout(seed=bad)
    assert presets.random_layout(seed=np.int64(3)).users == presets.random_layout(seed=3).users


def test_step_before_reset_raises() -> None:
    env = UavNomaEnv(presets.paper(), num_envs=2)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(torch.zeros(2, dtype=torch.long))


def test_float64_honoured_and_close_to_float32() -> None:
    scn = presets.reference_code(rmin=0.0)
    e32, e64 = UavNomaEnv(scn, 16), UavNomaEnv(scn, 16, dtype=torch.float64)
    o32, _ = e32.reset()
    o64, _ = e64.reset()
    assert o64.dtype == torch.float64 and e64.pos.dtype == e64.share.dtype == torch.float64
    g = torch.Generator().manual_seed(0)
    for _ in range(scn.num_steps):
        a = torch.randint(0, scn.num_actions, (16,), generator=g)
        o32, r32, _, _, i32 = e32.step(a)
        o64, r64, _, _, i64 = e64.step(a)
        assert r64.dtype == i64["se"].dtype == i64["alpha"].dtype == torch.float64
    torch.testing.assert_close(r32.double(), r64, rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(o32.double(), o64, rtol=1e-5, atol=1e-5)


def test_int32_actions_accepted() -> None:
    env = UavNomaEnv(presets.paper(), num_envs=3)
    env.reset()
    _, r, _, _, _ = env.step(torch.tensor([0, 5, 31], dtype=torch.int32))
    assert r.shape == (3,)


def test_rollout_metrics_match_manual_loop() -> None:
    scn = presets.reference_code(num_steps=40, rmin=0.8)
    env = UavNomaEnv(scn, 4, dtype=torch.float64)
    policy = lambda obs, t: (torch.arange(4) * 5 + t * (torch.arange(4) + 1)) % 32  # noqa: E731
    res = rollout(env, policy, record=True)
    env.reset()
    tot_r, tot_se = torch.zeros(4, dtype=torch.float64), torch.zeros(4, 4, dtype=torch.float64)
    met = torch.zeros(4, dtype=torch.long)
    for t in range(40):
        _, r, _, _, info = env.step(policy(None, t))
        tot_r, tot_se = tot_r + r, tot_se + info["se"]
        met += (info["se"] >= 0.8).all(-1)
    assert sorted(set(met.tolist())) == sorted(met.tolist()) and int(met.min()) < 40  # four different counts
    assert res.steps_meeting_rmin.tolist() == met.tolist()
    assert [res.summary(i)["steps_meeting_rmin"] for i in range(4)] == met.tolist()
    torch.testing.assert_close(res.mean_reward, tot_r / 40)
    torch.testing.assert_close(res.mean_se, tot_se / 40)
    torch.testing.assert_close(res.sum_rate_gbps, 2.0 * (tot_se / 40).sum(-1))
    torch.testing.assert_close(res.ee_gbit_per_joule, res.sum_rate_gbps / (0.1 + 10.0))
    assert res.actions.shape == (40, 4) and res.se_trace.shape == (40, 4, 4)


# ---- the action table -----------------------------------------------------------------------------
def test_action_table_published_order_k2() -> None:
    table = action_table(2)
    assert table.shape == (32, 5) and num_actions(2) == 32
    xy = [(1, 1), (-1, -1), (-1, 1), (1, -1)]
    da = [(1, 1), (1, -1), (-1, 1), (-1, -1)]
    for i in range(32):
        j = i % 16
        want = [*xy[j % 4], 1 if i < 16 else -1, *da[j // 4]]
        assert table[i].tolist() == want, i


@pytest.mark.parametrize("K", [0, 1, 2, 3])
def test_action_table_general_k(K: int) -> None:
    table = action_table(K, dtype=torch.float64)
    n, half = 8 * 2**K, 4 * 2**K
    assert table.shape == (n, 3 + K) and table.dtype == torch.float64 and num_actions(K) == n
    for i in range(n):
        j = i % half
        c = j // 4
        shares = [-1 if (c >> (K - 1 - k)) & 1 else 1 for k in range(K)]
        assert table[i].tolist() == [*XY_SIGNS[j % 4], 1 if i < half else -1, *shares], i
    assert len({tuple(r) for r in table.tolist()}) == n  # every action distinct


def test_action_table_refuses_more_clusters_than_a_scenario_takes() -> None:
    """Past a scenario's 8 clusters the table is refused by name (30 clusters asked for 64 GB)."""
    import numpy as np

    assert action_table(np.int64(8)).shape == (2048, 11)
    for bad in (9, 30):
        with pytest.raises(ValueError, match="num_pairs: must be at most 8"):
            action_table(bad)
    for bad in (-1, 1.5, None):
        with pytest.raises(ValueError, match="num_pairs: must be an integer >= 0"):
            num_actions(bad)


@pytest.mark.parametrize("U,K", [(1, 0), (3, 1), (5, 2), (6, 3)])
def test_env_action_count_follows_clusters(U: int, K: int) -> None:
    scn = presets.random_layout(num_users=U)
    env = UavNomaEnv(scn, 2)
    assert scn.num_pairs == K and env.num_actions == 8 * 2**K
    assert env.action_table.shape == (8 * 2**K, 3 + K)


# ---- bad input ------------------------------------------------------------------------------------
@pytest.mark.parametrize("make,field", [
    (lambda: presets.get("nope"), "scenario"),
    (lambda: presets.reference_code(power_dbm=math.nan), "power_dbm"),
    (lambda: presets.paper(power_dbm=math.inf), "power_dbm"),
    (lambda: presets.paper(power_dbm=-math.inf), "power_dbm"),
    (lambda: presets.paper(rmin=-0.1), "rmin"),
    (lambda: presets.paper(rmin=math.nan), "rmin"),
    (lambda: presets.paper(w_s=-1.0), "w_s: a reward weight must lie in"),
    (lambda: presets.reference_code(w_r=1e35), "w_r: a reward weight must lie in"),
    (lambda: presets.paper(w_u=math.inf), "w_u"),
    (lambda: presets.paper(users=()), "users"),
    (lambda: presets.random_layout(num_users=0), "num_users"),
    (lambda: presets.random_layout(num_users=17), "users: at most 16"),
    (lambda: presets.paper(users=((0.0, 0.0), (60.0, 0.0))), "users"),
    (lambda: presets.reference_code(users=((-1.0, 5.0),)), "users"),
    (lambda: presets.paper(users=((0.0, 0.0, 1.0),)), "users"),
    (lambda: presets.paper(h_min=0.0), "h_min"),
    (lambda: presets.paper(h_min=-5.0), "h_min"),
    (lambda: presets.paper(num_steps=0), "num_steps"),
    (lambda: presets.paper(pairing="random"), "pairing"),
    (lambda: presets.reference_code(obs_state="next"), "obs_state"),
    (lambda: presets.paper(timing="pre_move", obs_state="current", los_model="al_hourani"),
     "obs_state: 'current' with timing 'pre_move', observation 'paper' and a random LoS"),
    (lambda: presets.paper().replace(bogus=1), "bogus"),
    (lambda: UavNomaEnv(presets.paper(), num_envs=0), "num_envs"),
    (lambda: UavNomaEnv(presets.paper(), dtype=torch.float16), "dtype"),
    (lambda: presets.paper().replace(users=(("a", 1.0),)), r"users: each user's \(x, y\) must be numbers"),
    (lambda: presets.paper().replace(start="123"), r"start: must be an \(x, y, h\) triple of numbers"),
    (lambda: presets.paper().replace(start=(0.0, 0.0, "x")), r"start: the \(x, y, h\) must be numbers"),
    (lambda: UavNomaEnv(presets.paper(), compile="off"), r"compile: must be True or False, got 'off'"),
    (lambda: UavNomaEnv(presets.paper(), validate_actions=0), r"validate_actions: must be True or False"),
])
def test_bad_scenario_or_env_raises_naming_field(make, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        make()


def test_random_layout_draws_its_users_over_the_overridden_area() -> None:
    # the base preset's own users lie outside the smaller area: they must not be what gets checked
    for base in ("paper", "reference_code"):
        scn = presets.random_layout(seed=3, num_users=5, base=base, area_min=0.0, area_max=10.0,
                                    start=(5.0, 5.0, 50.0))
        assert scn.num_users == 5 and all(0.0 <= c <= 10.0 for u in scn.users for c in u), scn.users
    rng = random.Random(3)  # the draws of the base's own area, as before overrides could move it
    assert presets.random_layout(seed=3).users == tuple((rng.uniform(-50.0, 50.0), rng.uniform(-50.0, 50.0))
                                                        for _ in range(4))
    for kw, field in ((dict(area_max="ten"), "area_max: must be a finite number"),
                      (dict(area_min=5.0, area_max=5.0), "area_max: must be > area_min"),
                      (dict(area_min=20.0, area_max=30.0), "start: "),  # the paper's (0, 0): for the caller
                      (dict(users=((0.0, 0.0),)), "users: random_layout draws them")):
        with pytest.raises(ValueError, match=field):
            presets.random_layout(**kw)


def test_sixteen_users_are_the_most() -> None:
    scn = presets.random_layout(num_users=16)
    assert scn.num_pairs == 8 and scn.num_actions == 2048


@pytest.mark.parametrize("users", [
    torch.zeros(4, 3),  # wrong last dim
    torch.zeros(3, 2),  # wrong user count
    torch.zeros(2, 4, 2),  # wrong batch
    torch.zeros(5, 4, 2, 1),
    torch.zeros(8),
])
def test_bad_users_shape_raises(users: torch.Tensor) -> None:
    with pytest.raises(ValueError, match="users"):
        UavNomaEnv(presets.paper(), num_envs=5, users=users)


@pytest.mark.parametrize("users", [torch.full((4, 2), 60.0),
                                   torch.tensor([[0.0, 0.0]] * 3 + [[math.nan, 0.0]])])
def test_users_tensor_outside_area_or_nan_raises(users: torch.Tensor) -> None:
    env = UavNomaEnv(presets.paper(), num_envs=2)
    with pytest.raises(ValueError, match="users"):
        env.set_users(users)
    with pytest.raises(ValueError, match="users"):
        env.reset(users=users)


@pytest.mark.parametrize("actions,exc", [
    (torch.zeros(3, dtype=torch.long), ValueError),  # wrong shape
    (torch.zeros(4, 1, dtype=torch.long), ValueError),
    (torch.zeros((), dtype=torch.long), ValueError),
    (torch.zeros(4), TypeError),  # float actions
    (torch.zeros(4, dtype=torch.float64), TypeError),
    (torch.zeros(4, dtype=torch.bool), TypeError),
    ([0, 1, 2, 3], TypeError),  # not a tensor
    (torch.tensor([0, 1, -1, 2]), ValueError),  # negative
    (torch.tensor([0, 1, 32, 2]), ValueError),  # >= n_actions
    (torch.tensor([0, 1, 2, 1000]), ValueError),
])
def test_bad_actions_raise_naming_actions(actions, exc) -> None:
    env = UavNomaEnv(presets.reference_code(), num_envs=4)
    env.reset()
    with pytest.raises(exc, match="actions"):
        env.step(actions)


def test_scenario_is_frozen_and_round_trips() -> None:
    scn = presets.reference_code(rmin=1.5)
    with pytest.raises(AttributeError):
        scn.rmin = 0.0  # type: ignore[misc]
    assert Scenario.from_dict(scn.to_dict()) == scn


@pytest.mark.slow
def test_compiled_step_matches_eager() -> None:
    """compile=True runs torch.compile(step_physics): same numbers up to float rounding."""
    scn = presets.paper(rmin=0.5, los_model="al_hourani", num_steps=30)
    eager = UavNomaEnv(scn, 16, dtype=torch.float64, seed=2)
    comp = UavNomaEnv(scn, 16, dtype=torch.float64, seed=2, compile=True)
    torch.testing.assert_close(eager.reset()[0], comp.reset()[0])
    g = torch.Generator().manual_seed(0)
    for _ in range(scn.num_steps):
        a = torch.randint(0, scn.num_actions, (16,), generator=g)
        o1, r1, _, t1, i1 = eager.step(a)
        o2, r2, _, t2, i2 = comp.step(a)
        torch.testing.assert_close(o1, o2, rtol=1e-12, atol=1e-12)
        torch.testing.assert_close(r1, r2, rtol=1e-12, atol=1e-12)
        torch.testing.assert_close(i1["se"], i2["se"], rtol=1e-12, atol=1e-12)
        assert torch.equal(t1, t2)


def test_env_arguments_are_checked_by_name() -> None:
    scn = presets.reference_code(num_steps=5)
    for kwargs, message in (({"seed": 1.7}, "seed: must be None or an integer"),
                            ({"seed": 2**70}, "seed: must be None or an integer"),
                            ({"device": "meta"}, "device: 'meta' is a meta device"),
                            ({"device": "no-such-device"}, "device: ")):
        with pytest.raises(ValueError, match=message):
            UavNomaEnv(scn, **kwargs)
    with pytest.raises(ValueError, match="scenario: must be a Scenario"):
        UavNomaEnv(None)
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="device: CUDA is not available"):
            UavNomaEnv(scn, device="cuda")
    with pytest.raises(ValueError, match="num_pairs: must be an integer >= 0"):
        num_actions(-1)


def test_scenarios_whose_snr_overflows_float32_are_refused() -> None:
    """noise_dbm -400 took the env's float32 rates to inf and NaN; the rule bounds P_T + gains - noise."""
    base = presets.reference_code()
    for change in ({"noise_dbm": -400.0}, {"noise_figure_db": -500.0}, {"gain_const": 1e30}):
        with pytest.raises(ValueError, match=r"noise_dbm: .* a link's SNR at 1 m reaches .* above 300"):
            base.replace(**change)
    ok = base.replace(power_dbm=100.0, noise_dbm=-150.0)  # 254 dB: still finite
    env = UavNomaEnv(ok, num_envs=4, seed=0)
    env.reset()
    _, r, _, _, info = env.step(torch.zeros(4, dtype=torch.long))
    assert torch.isfinite(r).all() and torch.isfinite(info["se"]).all()


@pytest.mark.parametrize("scn", [presets.reference_code(rmin=0.5),
                                 presets.reference_code(los_model="al_hourani", num_steps=40),
                                 presets.paper(timing="pre_move", rmin=0.5, num_steps=40)],
                         ids=["reference_code", "random_los", "paper_pre_move"])
def test_obs_state_current_is_the_next_steps_rates_observation(scn) -> None:
    """Under pre_move timing, obs_state 'current' returns at step t what 'rates' returns at step t + 1
    (the state after move t), with the same rewards and SE; the reset observation is the same."""
    B, T = 5, scn.num_steps
    acts = torch.randint(0, scn.num_actions, (T, B), generator=torch.Generator().manual_seed(1))
    lagged = UavNomaEnv(scn, B, dtype=torch.float64, seed=3)
    now = UavNomaEnv(scn.replace(obs_state="current"), B, dtype=torch.float64, seed=3)
    o_lag, _ = lagged.reset()
    o_now, _ = now.reset()
    torch.testing.assert_close(o_now, o_lag, rtol=0, atol=0)
    for t in range(T):
        o_lag, r_lag, _, _, i_lag = lagged.step(acts[t])
        if t:
            torch.testing.assert_close(o_lag, o_now, rtol=1e-12, atol=1e-12)
        o_now, r_now, _, _, i_now = now.step(acts[t])
        torch.testing.assert_close(r_now, r_lag, rtol=0, atol=0)
        torch.testing.assert_close(i_now["se"], i_lag["se"], rtol=0, atol=0)
    assert not torch.equal(o_now, o_lag)


def test_a_gain_reading_layout_without_gains_is_refused() -> None:
    """The 'paper' layout reads path gains; an ObsInput without them (what obs_state 'current' passes
    for a gain-free layout) is refused with a message, not turned into NaNs or a TypeError."""
    from prosky.sim.observation import ObsInput, observe

    scn = presets.paper()
    env = UavNomaEnv(scn, 2, dtype=torch.float64)
    env.reset()
    s = ObsInput(env.pos, env.share, env.users, None, env._alpha)
    with pytest.raises(ValueError, match="observation: 'paper' reads the path gains"):
        observe(scn, s)
    gain_free = ObsInput(env.pos, env.share, env.users, None, env._alpha)
    assert observe(presets.reference_code(), gain_free).shape == (2, 11)
