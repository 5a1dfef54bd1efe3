"""Constructive policies that come close to the episode bound, measured through the real env.

Both descend on h at every step (lower is better everywhere, and h_min clamps), move each pair's share
greedily (of its two options +-alpha_step, the one meeting rmin for both users, else the one with the
larger pair SE; when neither meets rmin, toward the closed-form split) and differ in x, y only:

* `FollowPath` replays a given sequence of (dx, dy) signs (the bound's optimal position trajectory).
* `TowardTarget` heads for a target point and, on target, picks the move whose next position has the
  best closed-form value, so it cycles around the target (every axis must move every step).

They read the env's state (pos, share) and map signs to action indices through the env's own action
table, so what `rollout` measures is what the env computes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch

from prosky.sim.actions import XY_SIGNS
from prosky.sim.env import UavNomaEnv
from prosky.sim.noma import spectral_efficiency, user_shares
from prosky.sim.rollout import Policy, rollout
from prosky.sim.scenario import Scenario

from .split import best_split, evaluate_positions, expand, scenario_clusters, snr_at


class GreedySharePolicy:
    """Base: h always down, greedy shares; subclasses choose (dx, dy). policy(obs, t) -> actions [1]."""

    def __init__(self, env: UavNomaEnv, constrained: bool = True) -> None:
        if env.num_envs != 1:
            raise ValueError(f"{type(self).__name__}: expects an env with num_envs == 1")
        self.env, self.s, self.constrained = env, env.scenario, constrained
        self.cl = scenario_clusters(self.s)
        table = env.action_table.round().long()  # [A, 3 + K]
        self.index = {tuple(row.tolist()): i for i, row in enumerate(table)}
        s = self.s
        self.lo = torch.tensor([s.area_min, s.area_min, s.h_min], dtype=torch.float64)
        self.hi = torch.tensor([s.area_max, s.area_max, s.h_max], dtype=torch.float64)
        self.step = torch.tensor([s.step_xy, s.step_xy, s.step_h], dtype=torch.float64)

    def moved(self, pos: torch.Tensor, moves: torch.Tensor) -> torch.Tensor:
        """Positions after sign rows moves [C, 3] from pos [3], clamped as the env clamps: [C, 3]."""
        return torch.minimum(torch.maximum(pos + moves * self.step, self.lo), self.hi)

    def xy_move(self, pos: torch.Tensor, t: int) -> tuple[int, int]:
        """(dx, dy) signs for step t (0-based) from position pos [3]."""
        raise NotImplementedError

    def share_signs(self, rate_pos: torch.Tensor, share: torch.Tensor) -> list[int]:
        """+-1 per pair: the greedy share move given the position the step's rates use."""
        s, cl = self.s, self.cl
        U = s.num_users
        snr = snr_at(s, rate_pos[None])  # [1, U]
        opts = (share[None] + torch.tensor([[1.0], [-1.0]], dtype=share.dtype) * s.alpha_step).clamp(0.0, 1.0)
        cl2 = expand(cl, 2)
        se = spectral_efficiency(snr.expand(2, U), user_shares(opts, cl2, U), cl2)  # [2, U] (same as env)
        f, g = cl.first[0], cl.second[0]  # [K]
        pair_sum = (se[:, f] + se[:, g]).tolist()  # [2][K]
        ok = ((se[:, f] >= s.rmin) & (se[:, g] >= s.rmin)).tolist()  # [2][K]
        want = best_split(snr, expand(cl, 1), s.rmin).share[0].tolist()  # [K] closed-form split
        signs = []
        for k in range(s.num_pairs):
            if self.constrained and ok[0][k] != ok[1][k]:
                signs.append(1 if ok[0][k] else -1)
            elif self.constrained and not ok[0][k]:  # neither meets rmin: head for the split
                signs.append(1 if want[k] >= float(share[k]) else -1)
            else:
                signs.append(1 if pair_sum[0][k] >= pair_sum[1][k] else -1)
        return signs

    def __call__(self, obs: torch.Tensor, t: int) -> torch.Tensor:
        """Action index [1] for the env's current state at step t (0-based)."""
        pos, share = self.env.pos[0].double(), self.env.share[0].double()
        mx, my = self.xy_move(pos, t)
        new = self.moved(pos, torch.tensor([[mx, my, -1.0]], dtype=torch.float64))[0]
        rate_pos = pos if self.s.timing == "pre_move" else new
        return torch.tensor([self.index[(mx, my, -1, *self.share_signs(rate_pos, share))]], dtype=torch.long)


class FollowPath(GreedySharePolicy):
    """Replays (dx, dy) signs moves[t] at step t."""

    def __init__(self, env: UavNomaEnv, moves: Sequence[tuple[int, int]], constrained: bool = True) -> None:
        super().__init__(env, constrained)
        self.moves = list(moves)

    def xy_move(self, pos: torch.Tensor, t: int) -> tuple[int, int]:
        """The recorded move of step t (the last one repeated past the end)."""
        return self.moves[min(t, len(self.moves) - 1)]


class TowardTarget(GreedySharePolicy):
    """Heads for target (x, y); an axis on target moves to the side with the better next position."""

    def __init__(self, env: UavNomaEnv, target_xy: tuple[float, float], share_grid: torch.Tensor | None,
                 constrained: bool = True) -> None:
        super().__init__(env, constrained)
        self.target = torch.tensor(target_xy, dtype=torch.float64)
        self.share_grid = share_grid

    def xy_move(self, pos: torch.Tensor, t: int) -> tuple[int, int]:
        """Toward the target; ties broken by the closed-form value of the next position."""
        diff = (self.target - pos[:2]).tolist()
        cands = [m for m in XY_SIGNS if all(abs(diff[a]) < 1e-9 or m[a] * diff[a] > 0 for a in range(2))]
        cands = cands or list(XY_SIGNS)
        new = self.moved(pos, torch.tensor([[mx, my, -1] for mx, my in cands], dtype=torch.float64))
        sp = evaluate_positions(self.s, new, self.cl, self.share_grid)
        score = torch.where(sp.feasible, sp.total + 1e6, sp.total_free) if self.constrained else sp.total_free
        return cands[int(score.argmax())]


def run_policy(scenario: Scenario, make_policy: Callable[[UavNomaEnv], Policy]) -> dict:
    """Run make_policy(env) for one episode of a float64 1-env UavNomaEnv; its measured summary.

    Adds final_position to `EpisodeResult.summary` (whose steps_meeting_rmin counts the steps where
    every user met rmin).
    """
    env = UavNomaEnv(scenario, num_envs=1, dtype=torch.float64, seed=0)
    res = rollout(env, make_policy(env))
    out = res.summary(0)
    out["final_position"] = [float(v) for v in env.pos[0]]
    return out
