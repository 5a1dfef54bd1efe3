"""The batched NOMA-mmWave UAV simulator: scenarios, physics as tensor functions, the env."""

from . import presets
from .actions import action_table, num_actions
from .env import UavNomaEnv
from .metrics import energy_efficiency, sum_rate_gbps
from .observation import obs_dim
from .rollout import EpisodeResult, rollout
from .scenario import Scenario

__all__ = [
    "Scenario", "UavNomaEnv", "presets", "action_table", "num_actions", "obs_dim",
    "rollout", "EpisodeResult", "sum_rate_gbps", "energy_efficiency",
]
