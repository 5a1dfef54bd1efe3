"""The oracle: the exact static optimum and upper bounds on a policy's episode sum rate.

No published work offers either. `static_optimum` (prosky.baselines.static) is the best hover point and
power split under every constraint; `episode_upper_bound` (prosky.baselines.episode) bounds what a
policy can reach in one episode from the start state under the movement and share-step limits, and
measures a constructive policy through the env to show the gap. Its `episode_upper_bound_gbps` (and
`episode_bound_gbps`, `fraction_of_bound`) bounds the policies that meet rmin at every step where some
reachable state can, the problem as posed; a policy that gives rmin up on some steps can beat it (the sum
rate counts every user's SE), and `episode_upper_bound_unconstrained_gbps` bounds every policy.
`evaluate` bundles both for the CLI.
"""

from __future__ import annotations

from prosky.sim.scenario import Scenario, check_scenario

from .episode import episode_upper_bound
from .split import best_split, evaluate_positions, share_lattice
from .static import static_optimum

__all__ = ["static_optimum", "episode_upper_bound", "evaluate", "best_split", "evaluate_positions",
           "share_lattice", "episode_bound_gbps", "fraction_of_bound"]


def episode_bound_gbps(scenario: Scenario) -> float | None:
    """The episode upper bound in Gbit/s alone (no constructive run); None where it is not defined."""
    check_scenario(scenario)
    if scenario.los_model != "always":
        return None
    return episode_upper_bound(scenario, constructive=False)["episode_upper_bound_gbps"]


def fraction_of_bound(scenario: Scenario, sum_rate_gbps: float | None) -> float | None:
    """sum_rate_gbps as a fraction of the scenario's episode upper bound (None where undefined): at most 1
    (up to float rounding) for a policy that meets rmin wherever it can, not for every policy."""
    bound = episode_bound_gbps(scenario)
    if sum_rate_gbps is None or not bound:
        return None
    return sum_rate_gbps / bound


def evaluate(scenario: Scenario, constructive: bool = True) -> dict:
    """Both oracle results in one JSON-able dict (the `prosky evaluate oracle` payload).

    sum_rate_gbps, se_bps_hz, ee_gbit_per_joule, rates, position, alpha, share, feasible, reason: the
    static optimum (sum_rate_gbps None when no position meets rmin); static_optimum_gbps,
    upper_bound_gbps, grid_share_gbps, unconstrained_gbps, domain, tolerance_gbps: its details;
    episode_upper_bound_gbps, episode_upper_bound_unconstrained_gbps, per_step_bound_gbps, bound_method,
    steps_constrained, constructive_gbps, constructive, gap_gbps, target: from `episode_upper_bound`;
    reward: the scenario's reward settings, which only the constructive policy's mean_reward depends on;
    wall_s: seconds for both.
    """
    check_scenario(scenario)
    stat = static_optimum(scenario)
    ep = episode_upper_bound(scenario, constructive=constructive)
    out = dict(stat, algo="oracle")
    for k in ("episode_upper_bound_gbps", "episode_upper_bound_unconstrained_gbps", "per_step_bound_gbps",
              "bound_method", "steps_constrained", "num_steps", "timing", "constructive_gbps", "constructive",
              "constructive_path_gbps", "constructive_target_gbps", "gap_gbps", "target"):
        out[k] = ep.get(k)
    out["reward"] = scenario.reward_settings
    out["wall_s"] = ep["wall_s"]
    bound, achieved = ep.get("episode_upper_bound_gbps"), ep.get("constructive_gbps")
    out["fraction_of_bound"] = achieved / bound if bound and achieved is not None else None
    return out
