"""The batched env against slow scalar per-step loops written here, independently of prosky.sim physics.

`PublishedLoop` follows reference/published.md literally (the published code's semantics, constants
hard-coded); `ScalarLoop` re-implements the general Scenario semantics (paper, random layouts, pairing,
timing, reward and observation choices) from the Scenario's fields with plain floats and `math`, one
env and one user at a time. Both are compared with the batched float64 env over whole episodes.
"""

from __future__ import annotations

import math
import random

import pytest
import torch

from prosky.sim import Scenario, UavNomaEnv, presets

RTOL, ATOL = 1e-9, 1e-12

# ---- the published code, literally ----------------------------------------------------------------
PUB_USERS = [(35.0, 54.0), (94.0, 1.0), (29.0, 45.0), (1.0, 97.0)]
PUB_XY = [(1, 1), (-1, -1), (-1, 1), (1, -1)]
PUB_DA = [(+1, +1), (+1, -1), (-1, +1), (-1, -1)]


def published_action(i: int) -> tuple[int, int, int, float, float]:
    """(dx, dy, dh, da1, da3) of action i, in the published order."""
    dh = +1 if i < 16 else -1
    j = i % 16
    dx, dy = PUB_XY[j % 4]
    s1, s3 = PUB_DA[j // 4]
    return dx, dy, dh, 0.01 * s1, 0.01 * s3


class PublishedLoop:
    """One env of the published code: 0..99 grid, |dx|+|dy|+h distance, pre-move gains."""

    def __init__(self, power_dbm: float, rmin: float) -> None:
        self.P = 10.0 ** ((power_dbm - 30.0) / 10.0) * 64.0  # P_T (W) x N_uav x N_ue
        self.N = 10.0 ** (-114.0 / 10.0) * 10.0 ** (5.0 / 10.0)  # -114 dBW thermal x 5 dB noise figure
        self.r = rmin
        self.x, self.y, self.h = 50.0, 50.0, 50.0
        self.a1, self.a3 = 0.5, 0.5

    def obs(self) -> list[float]:
        """[dx1, dy1, ..., dx4, dy4, a1, a3, h], UAV minus user."""
        out: list[float] = []
        for ux, uy in PUB_USERS:
            out += [self.x - ux, self.y - uy]
        return out + [self.a1, self.a3, self.h]

    def gain(self, ux: float, uy: float) -> float:
        d = abs(self.x - ux) + abs(self.y - uy) + self.h
        return 10.0**-6.4 * d**-2.0

    def step(self, i: int) -> dict:
        obs = self.obs()  # the returned observation is the pre-move one
        pre = (self.x, self.y, self.h)
        g = [self.gain(ux, uy) for ux, uy in PUB_USERS]  # gains before the move
        dx, dy, dh, da1, da3 = published_action(i)
        self.x = min(max(self.x + dx, 0.0), 99.0)
        self.y = min(max(self.y + dy, 0.0), 99.0)
        self.h = max(self.h + dh, 10.0)
        self.a1 = min(max(self.a1 + da1, 0.0), 1.0)
        self.a3 = min(max(self.a3 + da3, 0.0), 1.0)
        a = [self.a1, 1.0 - self.a1, self.a3, 1.0 - self.a3]
        se = [0.0] * 4
        for u, v in ((0, 1), (2, 3)):
            s, w = (u, v) if g[u] >= g[v] else (v, u)  # strong = larger gain; tie: first user
            se[s] = math.log2(1.0 + a[s] * g[s] * self.P / self.N)
            se[w] = math.log2(1.0 + a[w] * g[w] * self.P / (a[s] * g[w] * self.P + self.N))
        rew = 0.0
        for v in se:
            if v >= self.r:
                rew += 100.0
        if all(v >= self.r for v in se):
            rew += 10.0 * sum(se)
        rew += sum(se)
        return dict(obs=obs, reward=rew, se=se, gain=g, rate_pos=list(pre),
                    pos=[self.x, self.y, self.h], share=[self.a1, self.a3], alpha=a)


# ---- the general Scenario semantics, scalar -------------------------------------------------------
def scalar_action(i: int, K: int) -> tuple[int, int, int, list[int]]:
    """(dx, dy, dh, share signs per cluster) of action i for K two-user clusters (DESIGN.md)."""
    half = 4 * 2**K
    dh = +1 if i < half else -1
    j = i % half
    dx, dy = PUB_XY[j % 4]
    c = j // 4
    return dx, dy, dh, [-1 if (c >> (K - 1 - k)) & 1 else +1 for k in range(K)]


class ScalarLoop:
    """One env of any LoS Scenario, plain floats, one user at a time."""

    def __init__(self, scn: Scenario) -> None:
        self.s = scn
        self.users = [tuple(u) for u in scn.users]
        U = len(self.users)
        self.K = U // 2
        self.P = 10.0 ** ((scn.power_dbm - 30.0) / 10.0) * scn.n_uav_antennas * scn.n_ue_antennas
        self.N = 10.0 ** ((scn.noise_dbm + scn.noise_figure_db - 30.0) / 10.0)
        self.x, self.y, self.h = scn.start
        if scn.pairing == "index":
            self.pairs = [(2 * k, 2 * k + 1) for k in range(self.K)]
            self.single = U - 1 if U % 2 else None
        else:  # nearest to the start with the farthest, next nearest with next farthest
            order = sorted(range(U), key=lambda u: self.dist(*self.users[u]))
            self.pairs = [tuple(sorted((order[k], order[U - 1 - k]))) for k in range(self.K)]
            self.single = order[self.K] if U % 2 else None
        self.share = [scn.alpha_init] * self.K

    def dist(self, ux: float, uy: float) -> float:
        dx, dy, h = self.x - ux, self.y - uy, self.h
        if self.s.distance == "euclidean":
            return math.sqrt(dx * dx + dy * dy + h * h)
        return abs(dx) + abs(dy) + h

    def gains(self) -> list[float]:
        return [self.s.gain_const * self.dist(ux, uy) ** -self.s.path_loss_exp for ux, uy in self.users]

    def alphas(self) -> list[float]:
        a = [1.0] * len(self.users)
        for (u, v), sh in zip(self.pairs, self.share, strict=True):
            a[u], a[v] = sh, 1.0 - sh
        return a

    def obs(self, g: list[float]) -> list[float]:
        s, out = self.s, []
        if s.observation == "reference_code":
            for ux, uy in self.users:
                out += [self.x - ux, self.y - uy]
            return out + list(self.share) + [self.h]
        span = s.area_max - s.area_min
        gmax = s.gain_const * s.h_min ** -s.path_loss_exp
        a = self.alphas()
        for u, (ux, uy) in enumerate(self.users):
            out += [(self.x - ux) / span, (self.y - uy) / span, a[u], 10.0 * math.log10(g[u] / gmax) / 40.0]
        return out + [self.h / span]

    def reset(self) -> list[float]:
        return self.obs(self.gains())

    def step(self, i: int) -> dict:
        s = self.s
        pre, g_pre, obs_pre = [self.x, self.y, self.h], self.gains(), None
        if s.timing == "pre_move" and s.obs_state == "rates":
            obs_pre = self.obs(g_pre)
        dx, dy, dh, dsh = scalar_action(i, self.K)
        self.x = min(max(self.x + dx * s.step_xy, s.area_min), s.area_max)
        self.y = min(max(self.y + dy * s.step_xy, s.area_min), s.area_max)
        self.h = min(max(self.h + dh * s.step_h, s.h_min), s.h_max)
        self.share = [min(max(sh + d * s.alpha_step, 0.0), 1.0)
                      for sh, d in zip(self.share, dsh, strict=True)]
        g = g_pre if s.timing == "pre_move" else self.gains()
        a = self.alphas()
        se = [0.0] * len(self.users)
        for u, v in self.pairs:
            st, w = (u, v) if g[u] >= g[v] else (v, u)
            se[st] = math.log2(1.0 + a[st] * g[st] * self.P / self.N)
            se[w] = math.log2(1.0 + a[w] * g[w] * self.P / (a[st] * g[w] * self.P + self.N))
        if self.single is not None:
            se[self.single] = math.log2(1.0 + g[self.single] * self.P / self.N)
        sat = [v >= s.rmin for v in se]
        rew = s.w_s * sum(sat) + (s.w_r * sum(se) if all(sat) else 0.0)
        if s.reward == "paper":
            rew += s.w_u * sum(v for v, ok in zip(se, sat, strict=True) if not ok)
        else:
            rew += s.w_u * sum(se)
        obs = obs_pre if obs_pre is not None else self.obs(self.gains())  # the state after the move
        rate_pos = pre if s.timing == "pre_move" else [self.x, self.y, self.h]
        return dict(obs=obs, reward=rew, se=se, gain=g, rate_pos=rate_pos,
                    pos=[self.x, self.y, self.h], share=list(self.share), alpha=a)


# ---- action sequences -------------------------------------------------------------------------------
def action_sequences(n_actions: int, T: int, seed: int) -> list[list[int]]:
    """Per-env action lists: uniform, sticky (long runs, to reach the clamps) and constant extremes."""
    rng = random.Random(seed)
    half = n_actions // 2
    seqs = [[rng.randrange(n_actions) for _ in range(T)] for _ in range(2)]
    for _ in range(2):
        seq: list[int] = []
        while len(seq) < T:
            seq += [rng.randrange(n_actions)] * rng.randint(1, 80)
        seqs.append(seq[:T])
    seqs.append([half + 1 + 4 * (half // 4 - 1)] * T)  # down, (-1, -1), every share down
    seqs.append([0] * T)  # up, (+1, +1), every share up
    return seqs


def _close(name: str, got: torch.Tensor, want: list) -> None:
    """got [T, B, ...] against the scalar values want[t][b]; the message names the first bad step."""
    w = torch.tensor(want, dtype=torch.float64)
    bad = ~torch.isclose(got, w, rtol=RTOL, atol=ATOL)
    if bad.any():
        t, b = (int(v) for v in bad.nonzero()[0][:2])
        raise AssertionError(f"{name}: step {t} env {b}: got {got[t, b].tolist()}, want {w[t, b].tolist()}")


KEYS = ("obs", "reward", "se", "gain", "rate_pos", "pos", "share", "alpha")


def run_against(scn: Scenario, make_loop, seed: int = 0) -> list:
    """Run the batched float64 env and one scalar loop per env over a full episode; compare each step."""
    seqs = action_sequences(scn.num_actions, scn.num_steps, seed)
    B, T = len(seqs), scn.num_steps
    env = UavNomaEnv(scn, num_envs=B, dtype=torch.float64)
    loops = [make_loop() for _ in range(B)]
    obs, info = env.reset()
    first = [lp.obs() if isinstance(lp, PublishedLoop) else lp.reset() for lp in loops]
    _close("reset obs", obs[None], [first])
    acts = torch.tensor(seqs, dtype=torch.long).T  # [T, B]
    got: dict[str, list[torch.Tensor]] = {k: [] for k in KEYS}
    for t in range(T):
        obs, r, term, trunc, info = env.step(acts[t])
        for k, v in (("obs", obs), ("reward", r), ("se", info["se"]), ("gain", info["gain"]),
                     ("rate_pos", info["position"]), ("pos", env.pos), ("share", env.share),
                     ("alpha", info["alpha"])):
            got[k].append(v.clone())
        assert bool(trunc.all()) == (t == T - 1) and not bool(term.any())
    want = [[lp.step(int(acts[t, b])) for b, lp in enumerate(loops)] for t in range(T)]  # [T][B]
    for k in KEYS:
        _close(k, torch.stack(got[k]), [[want[t][b][k] for b in range(B)] for t in range(T)])
    return loops


@pytest.mark.parametrize("power_dbm,rmin", [(20.0, 0.0), (20.0, 0.5), (20.0, 1.0), (0.0, 1.0),
                                            (40.0, 3.0), (-10.0, 0.2)])
def test_reference_code_matches_published_loop(power_dbm: float, rmin: float) -> None:
    scn = presets.reference_code(power_dbm=power_dbm, rmin=rmin)
    loops = run_against(scn, lambda: PublishedLoop(power_dbm, rmin), seed=int(power_dbm * 10 + rmin * 7))
    # the constant sequences drove the state into every clamp
    assert (loops[-2].x, loops[-2].y, loops[-2].h, loops[-2].a1) == (0.0, 0.0, 10.0, 0.0)
    assert (loops[-1].x, loops[-1].y, loops[-1].a1, loops[-1].a3) == (99.0, 99.0, 1.0, 1.0)


def test_reference_code_general_loop_agrees_with_published_loop() -> None:
    """The two scalar loops agree on the reference_code scenario (cross-check of the test helpers)."""
    scn = presets.reference_code(rmin=0.7)
    a, b = PublishedLoop(20.0, 0.7), ScalarLoop(scn)
    assert a.obs() == b.reset()
    for i in action_sequences(32, 300, 5)[2]:
        ra, rb = a.step(i), b.step(i)
        for k in ra:
            assert ra[k] == pytest.approx(rb[k], rel=1e-12, abs=1e-15), k


SCENARIOS = {
    "paper": lambda: presets.paper(),
    "paper_rmin": lambda: presets.paper(power_dbm=10.0, rmin=1.0, w_r=1.0),
    "paper_near_far": lambda: presets.paper(pairing="near_far", rmin=0.5),
    "paper_pre_move_refobs": lambda: presets.paper(timing="pre_move", observation="reference_code",
                                                   reward="reference_code", rmin=1.0),
    "paper_pre_move_current": lambda: presets.paper(timing="pre_move", obs_state="current", rmin=0.5),
    "refcode_current": lambda: presets.reference_code(obs_state="current", rmin=1.0),
    "post_move_current": lambda: presets.paper(obs_state="current", rmin=0.5),
    "random3": lambda: presets.random_layout(seed=1, num_users=3, rmin=0.5),
    "random5": lambda: presets.random_layout(seed=2, num_users=5, rmin=1.0, pairing="near_far"),
    "random6": lambda: presets.random_layout(seed=3, num_users=6, rmin=0.3),
    "random5_refcode": lambda: presets.random_layout(seed=4, num_users=5, base="reference_code", rmin=1.0),
    "single_user": lambda: presets.paper(users=((10.0, -20.0),), rmin=2.0),
    "custom_steps": lambda: presets.paper(step_xy=2.5, step_h=3.0, alpha_step=0.05, h_max=80.0,
                                          alpha_init=0.3, num_steps=120, noise_figure_db=3.0),
}


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_scenarios_match_scalar_loop(name: str) -> None:
    scn = SCENARIOS[name]()
    run_against(scn, lambda: ScalarLoop(scn), seed=len(name))


def test_per_env_layouts_equal_separate_runs() -> None:
    """users=[B, U, 2] (a layout per env, near_far pairing per env) equals B single-env runs."""
    g = torch.Generator().manual_seed(3)
    for scn in (presets.paper(pairing="near_far", rmin=0.5), presets.random_layout(num_users=5)):
        B, U, T = 6, scn.num_users, scn.num_steps
        users = torch.rand(B, U, 2, generator=g, dtype=torch.float64) * 100.0 - 50.0  # [B, U, 2]
        acts = torch.randint(0, scn.num_actions, (T, B), generator=g)
        env = UavNomaEnv(scn, num_envs=B, dtype=torch.float64, users=users)
        singles = [UavNomaEnv(scn, num_envs=1, dtype=torch.float64, users=users[b]) for b in range(B)]
        by_scn = UavNomaEnv(scn.replace(users=tuple(map(tuple, users[0].tolist()))), 1, dtype=torch.float64)
        obs, _ = env.reset()
        for b, e in enumerate(singles):
            torch.testing.assert_close(obs[b : b + 1], e.reset()[0], rtol=1e-12, atol=1e-15)
        by_scn.reset()
        for t in range(T):
            obs, r, _, _, info = env.step(acts[t])
            for b, e in enumerate(singles):
                o1, r1, _, _, i1 = e.step(acts[t, b : b + 1])
                torch.testing.assert_close(obs[b : b + 1], o1, rtol=1e-12, atol=1e-15)
                torch.testing.assert_close(r[b : b + 1], r1, rtol=1e-12, atol=1e-15)
                torch.testing.assert_close(info["se"][b : b + 1], i1["se"], rtol=1e-12, atol=1e-15)
            o2, r2, _, _, _ = by_scn.step(acts[t, :1])
            torch.testing.assert_close(obs[:1], o2, rtol=1e-12, atol=1e-15)
            torch.testing.assert_close(r[:1], r2, rtol=1e-12, atol=1e-15)
