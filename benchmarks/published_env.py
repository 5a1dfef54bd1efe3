"""A scalar, one-env-at-a-time Python env with the published code's semantics (benchmark baseline).

Used by benchmarks/bench_neat_vs_neatpython.py as the env of the neat-python baseline loop (the way the
published code ran: one genome, one Python env step per network activation). Two flavours:

- `PublishedEnv`: plain floats and `math` (the fastest faithful scalar env; the conservative baseline).
- `PublishedEnvNumpy`: the same arithmetic on small numpy arrays, the style of the published code
  (np.sum(np.sqrt(np.square(...))) for the |dx| + |dy| + h "distance", np.log2 for the rates).

Semantics (reference/published.md, "What the published code computes"): 0..99 integer grid, UAV from
(50, 50, 50) with a1 = a3 = 0.5; users (35,54), (94,1), (29,45), (1,97); clusters (1,2), (3,4), the
strong user the one with the larger gain; gains at the pre-move position, rates with the post-move
shares; the returned observation is the pre-move one; reward +100 per user with SE >= r, ten-fold SEs
when all pass, plus every user's SE. `verify_against_prosky` checks both against prosky's batched env.

    python benchmarks/published_env.py      # runs the float64 cross-check against prosky's env
"""

from __future__ import annotations

import math
import random

import numpy as np

USERS = ((35.0, 54.0), (94.0, 1.0), (29.0, 45.0), (1.0, 97.0))
_XY = ((1, 1), (-1, -1), (-1, 1), (1, -1))
_DA = ((+1, +1), (+1, -1), (-1, +1), (-1, -1))
#: action index -> (dx, dy, dh, da1, da3), the published order.
ACTIONS = tuple((_XY[(i % 16) % 4][0], _XY[(i % 16) % 4][1], +1 if i < 16 else -1,
                 0.01 * _DA[(i % 16) // 4][0], 0.01 * _DA[(i % 16) // 4][1]) for i in range(32))
NUM_STEPS = 300


class PublishedEnv:
    """One env of the published code, plain floats. `reset() -> obs`; `step(a) -> (obs, reward, done, se)`."""

    def __init__(self, power_dbm: float = 20.0, rmin: float = 0.0, num_steps: int = NUM_STEPS) -> None:
        self.P = 10.0 ** ((power_dbm - 30.0) / 10.0) * 64.0  # P_T (W) x N_uav x N_ue
        self.N = 10.0 ** (-114.0 / 10.0) * 10.0 ** (5.0 / 10.0)  # -114 dBW thermal x 5 dB noise figure
        self.r, self.T = rmin, num_steps
        self.reset()

    def reset(self) -> list[float]:
        self.x, self.y, self.h = 50.0, 50.0, 50.0
        self.a1, self.a3 = 0.5, 0.5
        self.t = 0
        return self._obs()

    def _obs(self) -> list[float]:
        x, y = self.x, self.y
        return [x - 35.0, y - 54.0, x - 94.0, y - 1.0, x - 29.0, y - 45.0, x - 1.0, y - 97.0,
                self.a1, self.a3, self.h]

    def step(self, action: int) -> tuple[list[float], float, bool, list[float]]:
        obs = self._obs()  # the returned observation is the pre-move one
        x, y, h = self.x, self.y, self.h
        g = [10.0**-6.4 * (abs(x - ux) + abs(y - uy) + h) ** -2.0 for ux, uy in USERS]  # pre-move gains
        dx, dy, dh, da1, da3 = ACTIONS[action]
        self.x = min(max(x + dx, 0.0), 99.0)
        self.y = min(max(y + dy, 0.0), 99.0)
        self.h = max(h + dh, 10.0)
        self.a1 = min(max(self.a1 + da1, 0.0), 1.0)
        self.a3 = min(max(self.a3 + da3, 0.0), 1.0)
        a = (self.a1, 1.0 - self.a1, self.a3, 1.0 - self.a3)
        P, N = self.P, self.N
        se = [0.0, 0.0, 0.0, 0.0]
        for u, v in ((0, 1), (2, 3)):
            s, w = (u, v) if g[u] >= g[v] else (v, u)  # strong = larger gain; tie: first user
            se[s] = math.log2(1.0 + a[s] * g[s] * P / N)
            se[w] = math.log2(1.0 + a[w] * g[w] * P / (a[s] * g[w] * P + N))
        ok = [v >= self.r for v in se]
        total = sum(se)
        reward = 100.0 * sum(ok) + (10.0 * total if all(ok) else 0.0) + total
        self.t += 1
        return obs, reward, self.t >= self.T, se


class PublishedEnvNumpy(PublishedEnv):
    """The same env on small numpy arrays, as the published code wrote it (slower per step)."""

    def reset(self) -> np.ndarray:
        self.pos = np.array([50.0, 50.0, 50.0])
        self.users = np.array([[ux, uy, 0.0] for ux, uy in USERS])
        self.share = np.array([0.5, 0.5])
        self.t = 0
        return self._obs()

    def _obs(self) -> np.ndarray:
        d = (self.pos[None, :2] - self.users[:, :2]).reshape(-1)
        return np.concatenate([d, self.share, self.pos[2:]])

    def step(self, action: int) -> tuple[np.ndarray, float, bool, np.ndarray]:
        obs = self._obs()
        diff = self.pos[None, :] - self.users  # h - 0 in the last column
        dist = np.sum(np.sqrt(np.square(diff)), axis=1)  # |dx| + |dy| + h, as the published code
        g = 10.0**-6.4 * dist**-2.0
        dx, dy, dh, da1, da3 = ACTIONS[action]
        self.pos = self.pos + np.array([dx, dy, dh], dtype=float)
        self.pos[:2] = np.clip(self.pos[:2], 0.0, 99.0)
        self.pos[2] = max(self.pos[2], 10.0)
        self.share = np.clip(self.share + np.array([da1, da3]), 0.0, 1.0)
        a = np.array([self.share[0], 1.0 - self.share[0], self.share[1], 1.0 - self.share[1]])
        se = np.zeros(4)
        for u, v in ((0, 1), (2, 3)):
            s, w = (u, v) if g[u] >= g[v] else (v, u)
            se[s] = np.log2(1.0 + a[s] * g[s] * self.P / self.N)
            se[w] = np.log2(1.0 + a[w] * g[w] * self.P / (a[s] * g[w] * self.P + self.N))
        ok = se >= self.r
        reward = 100.0 * float(np.sum(ok)) + (10.0 * float(np.sum(se)) if bool(np.all(ok)) else 0.0)
        reward += float(np.sum(se))
        self.t += 1
        return obs, reward, self.t >= self.T, se


def verify_against_prosky(n_sequences: int = 4, seed: int = 0, rmins=(0.0, 1.0, 2.5)) -> int:
    """Assert both scalar envs give prosky's float64 per-step obs, rewards and per-user SEs; returns steps
    compared.

    Action sequences: uniform random, sticky runs and two constant ones that drive x, y, h and both
    shares into their clamps.
    """
    import torch

    from prosky.sim import UavNomaEnv, presets

    rng = random.Random(seed)
    checked = 0
    for rmin in rmins:
        seqs = []
        for k in range(n_sequences):
            if k % 2 == 0:
                seqs.append([rng.randrange(32) for _ in range(NUM_STEPS)])
            else:
                seq: list[int] = []
                while len(seq) < NUM_STEPS:
                    seq += [rng.randrange(32)] * rng.randint(1, 120)
                seqs.append(seq[:NUM_STEPS])
        seqs += [[29] * NUM_STEPS, [0] * NUM_STEPS]  # into every clamp: down, (-1, -1), shares down; up
        B = len(seqs)
        env = UavNomaEnv(presets.reference_code(rmin=rmin), num_envs=B, dtype=torch.float64)
        obs_t, _ = env.reset()
        envs = [cls(rmin=rmin) for cls in (PublishedEnv, PublishedEnvNumpy) for _ in range(B)]
        for j, e in enumerate(envs):
            np.testing.assert_allclose(np.asarray(e.reset(), dtype=float), obs_t[j % B].numpy(),
                                       rtol=1e-12, atol=1e-12)
        acts = torch.tensor(seqs, dtype=torch.long).T  # [T, B]
        for t in range(NUM_STEPS):
            obs_t, r_t, _, trunc, info = env.step(acts[t])
            for j, e in enumerate(envs):
                b = j % B
                obs, r, done, se = e.step(int(acts[t, b]))
                if not math.isclose(r, float(r_t[b]), rel_tol=1e-9, abs_tol=1e-9):
                    raise AssertionError(f"{type(e).__name__} rmin={rmin} step {t} seq {b}: reward {r} "
                                         f"!= prosky {float(r_t[b])}")
                np.testing.assert_allclose(np.asarray(obs, dtype=float), obs_t[b].numpy(), rtol=1e-12,
                                           atol=1e-12, err_msg=f"{type(e).__name__} step {t} seq {b}: obs")
                np.testing.assert_allclose(np.asarray(se, dtype=float), info["se"][b].numpy(), rtol=1e-9,
                                           atol=1e-9, err_msg=f"{type(e).__name__} step {t} seq {b}: SE")
                assert done == bool(trunc[b])
                checked += 1
    return checked


if __name__ == "__main__":
    print(f"published_env: {verify_against_prosky()} env steps match prosky's float64 env")
