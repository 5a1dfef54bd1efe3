"""UavNomaEnv: B copies of the network stepped together as tensors."""

from __future__ import annotations

import torch

from .actions import action_table
from .channel import path_gain
from .noma import make_clusters, spectral_efficiency, user_shares
from .observation import ObsInput, obs_dim, observe
from .reward import reward
from .scenario import Scenario


class UavNomaEnv:
    """A batch of `num_envs` UAV NOMA-mmWave networks, stepped synchronously.

    State is held as tensors: UAV position pos [B, 3], pair shares share [B, K], user layout
    users [B, U, 2] (a different layout per env is allowed: pass `users`). Every env resets together,
    so an episode is exactly `scenario.num_steps` steps and `truncated` is set on the last one; stepping
    past it raises until `reset()`. No Python loop over envs or users runs per step.
    """

    def __init__(self, scenario: Scenario, num_envs: int = 1, device: str | torch.device = "cpu",
                 dtype: torch.dtype = torch.float32, seed: int | None = 0,
                 users: torch.Tensor | None = None, validate_actions: bool = True) -> None:
        if not isinstance(num_envs, int) or isinstance(num_envs, bool) or num_envs < 1:
            raise ValueError(f"num_envs: must be an integer >= 1, got {num_envs!r}")
        if dtype not in (torch.float32, torch.float64):
            raise ValueError(f"dtype: must be torch.float32 or torch.float64, got {dtype}")
        self.scenario = scenario
        self.num_envs = num_envs
        self.device = torch.device(device)
        self.dtype = dtype
        self.validate_actions = validate_actions
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(0 if seed is None else int(seed))
        s = scenario
        self.num_users, self.num_pairs = s.num_users, s.num_pairs
        self.num_actions = s.num_actions
        self.obs_dim = obs_dim(s)
        self._table = action_table(s.num_pairs, dtype, self.device)  # [A, 3 + K]
        self._steps = torch.tensor([s.step_xy, s.step_xy, s.step_h], dtype=dtype, device=self.device)
        self._lo = torch.tensor([s.area_min, s.area_min, s.h_min], dtype=dtype, device=self.device)
        self._hi = torch.tensor([s.area_max, s.area_max, s.h_max], dtype=dtype, device=self.device)
        self._start = torch.tensor(s.start, dtype=dtype, device=self.device)
        self._snr_scale = s.snr_scale
        self.set_users(users)
        self.t = 0
        self._needs_reset = True

    @property
    def action_table(self) -> torch.Tensor:
        """[n_actions, 3 + K] signs of (dx, dy, dh, dshare_k) per action."""
        return self._table

    def set_users(self, users: torch.Tensor | None = None) -> None:
        """Set the user layouts: None (the scenario's), [U, 2] (one for all) or [B, U, 2] (one per env)."""
        s, B, U = self.scenario, self.num_envs, self.num_users
        if users is None:
            users = torch.tensor(s.users, dtype=self.dtype, device=self.device)
        users = torch.as_tensor(users, dtype=self.dtype, device=self.device)
        if users.dim() == 2:
            users = users.expand(B, -1, -1)
        if users.shape != (B, U, 2):
            raise ValueError(f"users: expected shape [{U}, 2] or [{B}, {U}, 2], got {list(users.shape)}")
        if not torch.isfinite(users).all():
            raise ValueError("users: positions must be finite")
        if ((users < s.area_min) | (users > s.area_max)).any():
            raise ValueError(f"users: every user must lie inside the area [{s.area_min}, {s.area_max}]^2")
        self.users = users.contiguous()  # [B, U, 2]
        start = self._start.expand(B, 3)
        self.clusters = make_clusters(self.users, s.pairing, start, s.distance)
        self._needs_reset = True

    def reset(self, seed: int | None = None, users: torch.Tensor | None = None):
        """Start every env's episode; returns (obs [B, obs_dim], info)."""
        if seed is not None:
            self.generator.manual_seed(int(seed))
        if users is not None:
            self.set_users(users)
        B, K = self.num_envs, self.num_pairs
        self.pos = self._start.expand(B, 3).clone()  # [B, 3]
        self.share = torch.full((B, K), self.scenario.alpha_init, dtype=self.dtype, device=self.device)
        self.t = 0
        self._needs_reset = False
        gain = path_gain(self.scenario, self.pos, self.users, self.generator)
        alpha = user_shares(self.share, self.clusters, self.num_users)
        obs = observe(self.scenario, ObsInput(self.pos, self.share, self.users, gain, alpha))
        return obs, {"position": self.pos.clone(), "alpha": alpha}

    def _check(self, actions: torch.Tensor) -> torch.Tensor:
        if not isinstance(actions, torch.Tensor):
            raise TypeError(f"actions: expected a LongTensor of shape [{self.num_envs}], got {type(actions)}")
        if actions.dtype not in (torch.int64, torch.int32, torch.int16, torch.int8, torch.uint8):
            raise TypeError(f"actions: expected an integer tensor, got dtype {actions.dtype}")
        if actions.shape != (self.num_envs,):
            raise ValueError(f"actions: expected shape [{self.num_envs}], got {list(actions.shape)}")
        if self.validate_actions and ((actions < 0) | (actions >= self.num_actions)).any():
            bad = actions[(actions < 0) | (actions >= self.num_actions)][0].item()
            raise ValueError(f"actions: each action must lie in [0, {self.num_actions}), got {bad}")
        return actions.to(self.device, torch.long)

    def step(self, actions: torch.Tensor):
        """Apply one action per env; returns (obs, reward [B], terminated [B], truncated [B], info).

        info['se'] [B, U] per-user SE of this step (bit/s/Hz); info['position'] [B, 3] and
        info['alpha'] [B, U] are the position and shares the rates were computed at.
        """
        if self._needs_reset:
            raise RuntimeError("step: call reset() first (the episode has ended or never started)")
        s = self.scenario
        move = self._table[self._check(actions)]  # [B, 3 + K]
        new_pos = torch.minimum(torch.maximum(self.pos + move[:, :3] * self._steps, self._lo), self._hi)
        new_share = (self.share + move[:, 3:] * s.alpha_step).clamp(0.0, 1.0)  # [B, K]
        alpha = user_shares(new_share, self.clusters, self.num_users)  # [B, U]
        if s.timing == "pre_move":  # gains and observation at the position before the move
            rate_pos = self.pos
            gain = path_gain(s, rate_pos, self.users, self.generator)  # [B, U]
            obs_alpha = user_shares(self.share, self.clusters, self.num_users)
            obs = observe(s, ObsInput(self.pos, self.share, self.users, gain, obs_alpha))
        else:
            rate_pos = new_pos
            gain = path_gain(s, rate_pos, self.users, self.generator)
            obs = None
        se = spectral_efficiency(gain * self._snr_scale, alpha, self.clusters)  # [B, U]
        r = reward(se, s.rmin, s.w_r, s.w_s, s.w_u, s.reward)  # [B]
        self.pos, self.share = new_pos, new_share
        if obs is None:
            obs = observe(s, ObsInput(self.pos, self.share, self.users, gain, alpha))
        self.t += 1
        done = self.t >= s.num_steps
        self._needs_reset = done
        terminated = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        truncated = torch.full((self.num_envs,), done, dtype=torch.bool, device=self.device)
        info = {"se": se, "position": rate_pos, "alpha": alpha, "gain": gain, "t": self.t}
        return obs, r, terminated, truncated, info
