"""Baselines on the ProSky simulator: the published model-based SoA and the exact oracle.

    from prosky.baselines.soa import soa                      # SoA: centroid hover, closed-form shares
    from prosky.baselines.oracle import static_optimum, episode_upper_bound, evaluate

Modules: `split` (closed-form best power split), `static` (best hover point), `episode` (upper bound on
an episode's mean sum rate), `constructive` (policies run through the env to show how close it is).
"""
