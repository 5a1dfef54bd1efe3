"""Named scenarios: the published code, the paper as written, and random layouts."""

from __future__ import annotations

import random
from collections.abc import Callable

import torch

from ..errors import MAX_SEED, as_integer, check_count
from .scenario import Scenario

#: Users of the published code on its 0..99 integer grid.
REFERENCE_USERS = ((35.0, 54.0), (94.0, 1.0), (29.0, 45.0), (1.0, 97.0))
#: Users of the paper, relative to the area's centre.
PAPER_USERS = ((4.0, 15.0), (-44.0, -49.0), (-5.0, 21.0), (47.0, 49.0))


def reference_code(**overrides) -> Scenario:
    """The published code's semantics, exactly (reference/published.md).

    Integer 0..99 grid, UAV from (50, 50, 50), |dx| + |dy| + h "distance", -84 dBm thermal noise with a
    5 dB noise figure, gains before the move with the shares after it, the 11-number raw observation
    and the code's reward (w_r = 10, w_s = 100, every user's SE added).
    """
    base = dict(
        name="reference_code", users=REFERENCE_USERS, area_min=0.0, area_max=99.0,
        start=(50.0, 50.0, 50.0), noise_figure_db=5.0, distance="reference_code",
        timing="pre_move", reward="reference_code", observation="reference_code",
        w_r=10.0, w_s=100.0, w_u=1.0,
    )
    base.update(overrides)
    return Scenario(**base)


def paper(**overrides) -> Scenario:
    """The paper as written: Euclidean 3D distance, area centred on the origin, -84 dBm noise.

    The move is applied before the rates are taken; the observation is the paper's per-user
    [dx, dy, alpha, g] plus h, scaled to O(1) (see `prosky.sim.observation`). Reward weights are the
    paper's rate/fairness setting (w_r = 10, w_s = 100, w_u = 1); the learning-curve setting is
    `paper(w_r=1.0, rmin=0.5)`.
    """
    base = dict(name="paper", users=PAPER_USERS, area_min=-50.0, area_max=50.0, start=(0.0, 0.0, 50.0))
    base.update(overrides)
    return Scenario(**base)


def random_layout(seed: int = 0, num_users: int = 4, base: str = "paper", **overrides) -> Scenario:
    """`num_users` users drawn uniformly over the area of preset `base` with a seeded RNG; `overrides`
    change other fields of the base (the area included: the users are drawn over the changed one)."""
    check_count("num_users", num_users)
    if as_integer(seed) is None or not 0 <= as_integer(seed) <= MAX_SEED:  # None too: a layout reproduces
        raise ValueError(f"seed: must be an integer in [0, 2^63 - 1], got {seed!r}")
    if "users" in overrides:
        raise ValueError("users: random_layout draws them; give num_users and seed instead")
    scn = get(base)
    lo, hi = (overrides.get(k, getattr(scn, k)) for k in ("area_min", "area_max"))
    # every override checked first, with stand-in users at the centre of the (changed) area
    numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (lo, hi))
    mid = (lo + hi) / 2 if numbers else lo  # a non-number is named by the replace below
    scn = scn.replace(**overrides, users=((mid, mid),) * len(scn.users))
    seed = int(seed)
    rng = random.Random(seed)
    if scn.distance == "reference_code":  # the published code lives on an integer grid
        users = tuple((float(rng.randint(int(lo), int(hi))), float(rng.randint(int(lo), int(hi))))
                      for _ in range(num_users))
    else:
        users = tuple((rng.uniform(lo, hi), rng.uniform(lo, hi)) for _ in range(num_users))
    return scn.replace(name=f"random_layout_{base}_{num_users}u_s{seed}", users=users)


def sample_layouts(scn: Scenario, n: int, generator: torch.Generator, dtype=torch.float32) -> torch.Tensor:
    """n random user layouts [n, U, 2] of the scenario's user count, uniform over its area (integer
    positions when the scenario lives on the published code's grid); for `UavNomaEnv(users=...)`."""
    lo, hi = scn.area_min, scn.area_max
    u = torch.rand((n, scn.num_users, 2), generator=generator, dtype=torch.float64)
    if scn.distance == "reference_code":
        pts = torch.floor(u * (int(hi) - int(lo) + 1)) + int(lo)
    else:
        pts = lo + u * (hi - lo)
    return pts.to(dtype)


#: name -> preset factory; `get` and the CLI's --scenario read this.
PRESETS: dict[str, Callable[..., Scenario]] = {
    "reference_code": reference_code,
    "paper": paper,
    "random_layout": random_layout,
}


def get(name: str, **overrides) -> Scenario:
    """The preset called `name` with keyword overrides of Scenario fields."""
    if name not in PRESETS:
        raise ValueError(f"scenario: unknown name {name!r}; known: {sorted(PRESETS)}")
    return PRESETS[name](**overrides)
