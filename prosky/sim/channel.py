"""Channel physics as pure tensor functions: distance, LoS probability, path gain."""

from __future__ import annotations

import math

import torch

from .scenario import Scenario


def distance(uav: torch.Tensor, users: torch.Tensor, metric: str = "euclidean") -> torch.Tensor:
    """UAV-to-user distance in metres.

    uav [..., 3] as (x, y, h); users [..., U, 2]; returns [..., U]. 'euclidean' is the 3D distance;
    'reference_code' is |dx| + |dy| + h, what the published code computes (it sums the square roots of
    the squared components).
    """
    # x and y apart: a broadcast over a trailing size-2 axis is several times slower at large batch
    dx = uav[..., 0:1] - users[..., 0]  # [..., U]
    dy = uav[..., 1:2] - users[..., 1]  # [..., U]
    h = uav[..., 2:3]  # [..., 1]
    if metric == "euclidean":
        return torch.sqrt(dx * dx + dy * dy + h * h)
    if metric == "reference_code":
        return dx.abs() + dy.abs() + h.abs()
    raise ValueError(f"distance: unknown metric {metric!r}")


def elevation_deg(uav: torch.Tensor, users: torch.Tensor) -> torch.Tensor:
    """Elevation angle of the UAV seen from each user, degrees. [..., 3], [..., U, 2] -> [..., U]."""
    dx = uav[..., 0:1] - users[..., 0]  # [..., U]
    dy = uav[..., 1:2] - users[..., 1]
    ground = torch.sqrt(dx * dx + dy * dy)
    return torch.rad2deg(torch.atan2(uav[..., 2:3].expand_as(ground), ground))


def los_probability(uav: torch.Tensor, users: torch.Tensor, a: float, b: float) -> torch.Tensor:
    """Al-Hourani LoS probability 1 / (1 + a exp(-b (theta - a))), theta the elevation in degrees."""
    theta = elevation_deg(uav, users)
    return 1.0 / (1.0 + a * torch.exp(-b * (theta - a)))


def path_gain(
    scn: Scenario,
    uav: torch.Tensor,
    users: torch.Tensor,
    generator: torch.Generator | None = None,
    uniform: torch.Tensor | None = None,
) -> torch.Tensor:
    """Linear path gain g of every link, [..., 3], [..., U, 2] -> [..., U].

    LoS links follow g = C d^-a. With scn.los_model == 'al_hourani' each link is LoS with the
    Al-Hourani probability and NLoS links use the NLoS constant and exponent; the link is LoS where
    `uniform` [..., U] (U(0, 1) draws, e.g. drawn ahead for a compiled step) is below that probability,
    or, without `uniform`, where a draw from `generator` is.
    """
    d = distance(uav, users, scn.distance)
    g_los = scn.gain_const * d.pow(-scn.path_loss_exp)
    if scn.los_model == "always":
        return g_los
    p = los_probability(uav, users, scn.al_hourani_a, scn.al_hourani_b)
    u = uniform if uniform is not None else torch.rand(p.shape, generator=generator, device=p.device,
                                                       dtype=p.dtype)
    g_nlos = scn.nlos_gain_const * d.pow(-scn.nlos_path_loss_exp)
    return torch.where(u < p, g_los, g_nlos)


def expected_path_gain(scn: Scenario, uav: torch.Tensor, users: torch.Tensor) -> torch.Tensor:
    """Mean path gain over the LoS draw (equals `path_gain` when every link is LoS)."""
    d = distance(uav, users, scn.distance)
    g_los = scn.gain_const * d.pow(-scn.path_loss_exp)
    if scn.los_model == "always":
        return g_los
    p = los_probability(uav, users, scn.al_hourani_a, scn.al_hourani_b)
    return p * g_los + (1 - p) * scn.nlos_gain_const * d.pow(-scn.nlos_path_loss_exp)


def max_path_gain(scn: Scenario) -> float:
    """The largest LoS gain any link can have (UAV straight above the user at h_min)."""
    return scn.gain_const * scn.h_min ** (-scn.path_loss_exp)


def db(x: torch.Tensor) -> torch.Tensor:
    """10 log10(x)."""
    return 10.0 * torch.log10(x)


LN2 = math.log(2.0)
