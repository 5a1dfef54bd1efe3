"""UavNomaEnv: B copies of the network stepped together as tensors."""

from __future__ import annotations

from typing import NamedTuple

import torch

from ..devices import checked_device
from ..errors import check_count, check_flag, check_seed
from .actions import action_table
from .channel import path_gain
from .noma import Clusters, make_clusters, spectral_efficiency, user_shares
from .observation import ObsInput, obs_dim, observe
from .reward import reward
from .scenario import GAIN_OBSERVATIONS, Scenario


class StepOut(NamedTuple):
    """What one step computes; `state` and `alpha` are the next step's inputs."""

    state: torch.Tensor  # [B, 3 + K] (x, y, h, share_1 .. share_K) after the move
    alpha: torch.Tensor  # [B, U] per-user shares after the move
    obs: torch.Tensor  # [B, obs_dim]
    reward: torch.Tensor  # [B]
    se: torch.Tensor  # [B, U] bit/s/Hz
    gain: torch.Tensor  # [B, U] path gains the rates used
    rate_pos: torch.Tensor  # [B, 3] position the rates were computed at


def step_physics(scn: Scenario, state: torch.Tensor, alpha: torch.Tensor, delta: torch.Tensor,
                 actions: torch.Tensor, lo: torch.Tensor, hi: torch.Tensor, users: torch.Tensor,
                 clusters: Clusters, uniform: torch.Tensor | None = None) -> StepOut:
    """One step of B envs as a pure function of tensors (what `UavNomaEnv.step` runs or compiles).

    state [B, 3 + K] before the move and alpha [B, U] its per-user shares; delta [A, 3 + K] the signed
    change of each action (action table x step sizes); actions [B] long, in range; lo, hi [3 + K] the
    bounds of the state; users [B, U, 2]; uniform [B, U] the LoS draws for los_model='al_hourani'.
    """
    new_state = torch.clamp(state + delta.index_select(0, actions), lo, hi)  # [B, 3 + K]
    new_alpha = user_shares(new_state[:, 3:], clusters, users.shape[-2])  # [B, U]
    pre = scn.timing == "pre_move"  # gains at the position before the move, else after it
    rate_pos = state[:, :3] if pre else new_state[:, :3]
    gain = path_gain(scn, rate_pos, users, uniform=uniform)  # [B, U]
    if pre and scn.obs_state == "rates":  # the published code: the state before the move
        obs = observe(scn, ObsInput(rate_pos, state[:, 3:], users, gain, alpha, state))
    else:  # the state after the move: where the rates were taken, or (pre_move) where the next ones are
        obs_pos, obs_gain = rate_pos, gain
        if pre:  # its gains only for a layout that reads them (Scenario allows that only with LoS 'always')
            obs_pos = new_state[:, :3]
            obs_gain = path_gain(scn, obs_pos, users) if scn.observation in GAIN_OBSERVATIONS else None
        obs = observe(scn, ObsInput(obs_pos, new_state[:, 3:], users, obs_gain, new_alpha, new_state))
    se = spectral_efficiency(gain * scn.snr_scale, new_alpha, clusters)  # [B, U]
    r = reward(se, scn.rmin, scn.w_r, scn.w_s, scn.w_u, scn.reward)  # [B]
    return StepOut(new_state, new_alpha, obs, r, se, gain, rate_pos)


class UavNomaEnv:
    """A batch of `num_envs` UAV NOMA-mmWave networks, stepped synchronously.

    State is held as tensors: UAV position pos [B, 3], pair shares share [B, K], user layout
    users [B, U, 2] (a different layout per env is allowed: pass `users`). Every env resets together,
    so an episode is exactly `scenario.num_steps` steps and `truncated` is set on the last one; stepping
    past it raises until `reset()`. No Python loop over envs or users runs per step. `compile=True`
    runs the step through `torch.compile(step_physics)`: same numbers up to float rounding; about 2x
    faster on CPU at tens of envs, not faster from a few thousand (benchmarks/bench_env.py); each new
    Scenario recompiles (torch's recompile limit applies).
    """

    def __init__(self, scenario: Scenario, num_envs: int = 1, device: str | torch.device = "cpu",
                 dtype: torch.dtype = torch.float32, seed: int | None = 0,
                 users: torch.Tensor | None = None, validate_actions: bool = True,
                 compile: bool = False) -> None:
        check_count("num_envs", num_envs)
        if dtype not in (torch.float32, torch.float64):
            raise ValueError(f"dtype: must be torch.float32 or torch.float64, got {dtype}")
        if not isinstance(scenario, Scenario):
            raise ValueError(f"scenario: must be a Scenario (see prosky.sim.presets), got "
                             f"{type(scenario).__name__}")
        check_seed("seed", seed)
        check_flag("validate_actions", validate_actions)
        check_flag("compile", compile)
        self.scenario = scenario
        self.num_envs = int(num_envs)
        self.device = checked_device(device)
        self.dtype = dtype
        self.validate_actions = validate_actions
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(0 if seed is None else int(seed))
        s = scenario
        self.num_users, self.num_pairs = s.num_users, s.num_pairs
        self.num_actions = s.num_actions
        self.obs_dim = obs_dim(s)
        K = s.num_pairs
        self._table = action_table(K, dtype, self.device)  # [A, 3 + K]
        steps = [s.step_xy, s.step_xy, s.step_h] + [s.alpha_step] * K
        self._delta = self._table * torch.tensor(steps, dtype=dtype, device=self.device)  # [A, 3 + K]
        self._lo = torch.tensor([s.area_min, s.area_min, s.h_min] + [0.0] * K, dtype=dtype,
                                device=self.device)  # [3 + K]
        self._hi = torch.tensor([s.area_max, s.area_max, s.h_max] + [1.0] * K, dtype=dtype,
                                device=self.device)  # [3 + K]
        self._start = torch.tensor(s.start, dtype=dtype, device=self.device)
        self._step_fn = torch.compile(step_physics) if compile else step_physics
        self.set_users(users)
        self.t = 0
        self._needs_reset = True

    @property
    def pos(self) -> torch.Tensor:
        """UAV position [B, 3] (x, y, h) (read-only view of the state)."""
        return self._state[:, :3]

    @property
    def share(self) -> torch.Tensor:
        """First-user power share of each two-user cluster [B, K] (read-only view of the state)."""
        return self._state[:, 3:]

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
        check_seed("seed", seed)
        if seed is not None:
            self.generator.manual_seed(int(seed))
        if users is not None:
            self.set_users(users)
        B, K = self.num_envs, self.num_pairs
        share = torch.full((B, K), self.scenario.alpha_init, dtype=self.dtype, device=self.device)
        self._state = torch.cat([self._start.expand(B, 3), share], dim=1)  # [B, 3 + K]
        self.t = 0
        self._needs_reset = False
        gain = path_gain(self.scenario, self.pos, self.users, self.generator)
        self._alpha = user_shares(self.share, self.clusters, self.num_users)  # [B, U]
        obs = observe(self.scenario, ObsInput(self.pos, self.share, self.users, gain, self._alpha,
                                              self._state))
        return obs, {"position": self.pos.clone(), "alpha": self._alpha.clone()}

    def _check(self, actions: torch.Tensor) -> torch.Tensor:
        if not isinstance(actions, torch.Tensor):
            raise TypeError(f"actions: expected a LongTensor of shape [{self.num_envs}], got {type(actions)}")
        if actions.dtype not in (torch.int64, torch.int32, torch.int16, torch.int8, torch.uint8):
            raise TypeError(f"actions: expected an integer tensor, got dtype {actions.dtype}")
        if actions.shape != (self.num_envs,):
            raise ValueError(f"actions: expected shape [{self.num_envs}], got {list(actions.shape)}")
        if self.validate_actions:
            lo, hi = torch.aminmax(actions)
            if lo < 0 or hi >= self.num_actions:
                bad = int(lo) if lo < 0 else int(hi)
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
        actions = self._check(actions)
        uniform = None
        if s.los_model == "al_hourani":  # drawn here so that the step itself stays a pure function
            uniform = torch.rand((self.num_envs, self.num_users), generator=self.generator,
                                 dtype=self.dtype, device=self.device)
        out = self._step_fn(s, self._state, self._alpha, self._delta, actions, self._lo, self._hi,
                            self.users, self.clusters, uniform)
        self._state, self._alpha = out.state, out.alpha
        self.t += 1
        done = self.t >= s.num_steps
        self._needs_reset = done
        terminated = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        truncated = torch.full((self.num_envs,), done, dtype=torch.bool, device=self.device)
        # copies: under post_move the position is the state's own tensor, and the shares are always
        info = {"se": out.se, "position": out.rate_pos.clone(), "alpha": out.alpha.clone(), "gain": out.gain,
                "t": self.t}
        return out.obs, out.reward, terminated, truncated, info

    def functional(self):
        """(step, state, alpha): a pure `step(state, alpha, actions) -> StepOut` with this env's constants
        bound, and the current state [B, 3 + K] and shares [B, U] — for fusing the env into a compiled
        rollout (no validation, LoS always; see prosky.train.evaluator)."""
        if self.scenario.los_model != "always":
            raise ValueError("functional: only los_model='always' has a pure step without random draws")
        if self._needs_reset:
            raise RuntimeError("functional: call reset() first")
        s, delta, lo, hi, users, clusters = (self.scenario, self._delta, self._lo, self._hi, self.users,
                                             self.clusters)

        def step(state: torch.Tensor, alpha: torch.Tensor, actions: torch.Tensor) -> StepOut:
            return step_physics(s, state, alpha, delta, actions, lo, hi, users, clusters, None)

        return step, self._state, self._alpha
