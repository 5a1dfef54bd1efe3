"""Episode metrics: sum rate in Gbit/s and energy efficiency in Gbit/J."""

from __future__ import annotations

import torch

from .scenario import Scenario


def sum_rate_gbps(mean_sum_se: torch.Tensor | float, scn: Scenario) -> torch.Tensor | float:
    """W x (mean over the episode's steps of the users' summed SE) / 1e9."""
    return mean_sum_se * scn.bandwidth_hz / 1e9


def energy_efficiency(sum_rate: torch.Tensor | float, scn: Scenario) -> torch.Tensor | float:
    """Sum rate [Gbit/s] / (P_T [W] + circuit power [W]), Gbit/J."""
    return sum_rate / (scn.power_w + scn.circuit_power_w)
