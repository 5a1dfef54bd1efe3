"""Champion quality on the published experiment: K seeds x the R_min sweep, against the published
ProSky row and the oracle's episode bound.

    python benchmarks/bench_quality.py [--rmin 0 0.5 1 1.5 2 2.5] [--seeds 10] [--first-seed 0]
                                       [--generations 1000] [--pop-size 50] [--marks 100 300]
                                       [--observation reference_code|paper] [--obs-state rates|current]
                                       [--engine tables|objects|neat-python]
                                       [--config INI] [--disable-prob P]
                                       [--reward paper|reference_code] [--w-u W]
                                       [--restart-after N] [--no-compile]
                                       [--out runs/bench_quality.json]

For every r: `--seeds` independent populations (seeds F..F+K-1, F = --first-seed) evolve together in
one batched evaluation (the published config, pop 50 unless --pop-size, reference_code at P_T = 20
dBm); each population's champion (best genome ever seen) then runs one greedy episode, compiled
alone, in a fresh env: at the end and, with --marks, also after those earlier generations (a row
each; the run goes on unchanged). Prints mean and standard deviation of the champions' sum rate, the
published ProSky value and the episode upper bound (of the policies meeting R_min wherever they can:
the JSON's steps_meeting_rmin says how far each champion's episode is one), and writes everything as
JSON after every row.
A population whose every species stagnates (the published max_stagnation is 1000, so only past
generation 1000) stops there with its champion, and the others go on (prosky's engines; with
`--engine neat-python` it ends the r, the row's `all_stopped` is then true and `stopped_seeds` empty):
a row's `generations_reached` gives each seed's generations, and its generations read "(K stopped)"
when K populations stopped before them, "(stopped)" when every one did, which ends the r.
`--observation paper` trains on the scaled per-user inputs instead of the published 11 raw numbers
(physics, reward and NEAT config unchanged). `--obs-state current` shows the networks the state after
each move instead of the published code's one move behind (physics and rates unchanged: they still
take the position before the move). `--engine` picks the NEAT engine (default: tables);
`--engine neat-python` evolves with neat-python itself (the optional benchmark dependency, the
reference for NEAT's semantics): one `neat.Population` per seed, each generation's genomes scored by
prosky's compiled evaluator (the same fitness as the other engines), each seed with its own `random`
state so that the interleaved seeds run as they would alone. Whichever neat-python is importable runs
(its version goes into the JSON rows): 2.0 as installed by the bench extra, or 0.92, the release of the
published code's time, from a folder put first on the path (`pip install --no-deps --target DIR
neat-python==0.92`, then `PYTHONPATH=DIR`); 0.92's `Population` takes no seed, so `random` is seeded
before each is made.
`--config` trains with another neat-python INI instead of the published one (sized to the scenario's
inputs and actions as the published one is); the JSON rows name it. Like `prosky train neat`, the
default is the published INI bred as neat-python 0.92 bred it (`enabled_crossover_disable_prob = 0`,
`PUBLISHED_CODE_RULES`), and an INI given with `--config` is read as written. `--disable-prob P` sets
that key for prosky's engines (0.75: neat-python 2.0's rule); the rows record the value used.
`--reward` and `--w-u` train on another reward than the published code's (`--reward paper`: the paper's
equation, whose last term counts only the unsatisfied users' SE; `--w-u` its weight, 1 by default);
the sum rates, the bound and steps_meeting_rmin do not depend on the reward, so the rows compare with
the published ones as they are. `--restart-after N` restarts a population afresh once its every species
has gone N generations without improving, keeping its champion (`prosky train neat --restart-after`:
max_stagnation = N, reset_on_extinction = True; prosky's engines only).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import inspect
import json
import os
import random
import statistics
import time
from pathlib import Path

import torch

from prosky.baselines.oracle import episode_bound_gbps
from prosky.neat import CompleteExtinctionException
from prosky.sim import UavNomaEnv, presets
from prosky.sim.observation import OBSERVATIONS
from prosky.sim.scenario import MAX_REWARD_WEIGHT, OBS_STATES
from prosky.train.evaluator import PopulationEvaluator
from prosky.train.neat_trainer import ENGINES, NeatTrainer, neat_config_for, with_restarts
from prosky.train.run_neat import champion_episode

#: Published ProSky sum rate (Gbit/s) at P_T = 20 dBm by r (reference/published.md).
PUBLISHED = {0.0: 36.75, 0.5: 36.61, 1.0: 36.18, 1.5: 36.02, 2.0: 35.15, 2.5: 33.89}


class NeatPythonTrainer:
    """neat-python's own `Population`s (one per seed), scored by prosky's batched evaluator: the part of
    `NeatTrainer` that bench_quality uses (`run`, `champions`, `generation`)."""

    def __init__(self, scenario, config, seeds: list[int], compile: bool, ini: str | None) -> None:
        try:
            import neat  # the optional benchmark dependency
        except ImportError as e:
            raise SystemExit("--engine neat-python: needs neat-python (pip install -e \".[bench]\")") from e

        from prosky.train.neat_trainer import PUBLISHED_INI

        self.neat, self.scenario, self.config, self.compile = neat, scenario, config, compile
        self.np_config = neat.Config(neat.DefaultGenome, neat.DefaultReproduction, neat.DefaultSpeciesSet,
                                     neat.DefaultStagnation, str(ini or PUBLISHED_INI))
        gc = self.np_config.genome_config  # sized to the scenario as neat_config_for sizes ours
        gc.num_inputs, gc.num_outputs = config.genome.num_inputs, config.genome.num_outputs
        gc.input_keys, gc.output_keys = list(config.genome.input_keys), list(config.genome.output_keys)
        self.np_config.pop_size = config.neat.pop_size
        self.populations, self.states = [], []
        seeded = "seed" in inspect.signature(neat.Population).parameters  # neat-python >= 1.0
        for s in seeds:
            if not seeded:  # 0.92, the version of the published code's time: seed `random` first
                random.seed(s)
            self.populations.append(neat.Population(self.np_config, **({"seed": s} if seeded else {})))
            self.states.append(random.getstate())  # (with seed=, Population seeds `random` globally)
        self.evaluators: dict[int, PopulationEvaluator] = {}  # by population size (neat-python's varies)

    @property
    def generation(self) -> int:
        """Generations every population has completed."""
        return min(p.generation for p in self.populations)

    # NeatTrainer's stop record, empty: a stop here ends the r (`run` raises)
    extinct: dict[int, str] = {}

    def generations_reached(self) -> list[int]:
        return [self.generation] * len(self.populations)

    def extinction_summary(self) -> str:
        return ""

    def _fitness(self, items, _config) -> None:
        genomes = [g for _, g in items]
        ev = self.evaluators.get(len(genomes))
        if ev is None:
            env = UavNomaEnv(self.scenario, num_envs=len(genomes))
            ev = self.evaluators[len(genomes)] = PopulationEvaluator(env, self.config, len(genomes),
                                                                     compile=self.compile)
        for g, f in zip(genomes, ev.evaluate(genomes)[0].tolist(), strict=True):
            g.fitness = f

    def run(self, generations: int) -> None:
        """Step every population up to `generations` in total, each on its own `random` state."""
        while self.generation < generations:
            for k, pop in enumerate(self.populations):
                random.setstate(self.states[k])
                try:
                    pop.run(self._fitness, 1)
                except self.neat.CompleteExtinctionException as e:
                    raise CompleteExtinctionException(f"seed index {k}: neat-python: every species "
                                                      "stagnated") from e
                self.states[k] = random.getstate()

    def champions(self) -> list:
        return [p.best_genome for p in self.populations]


def run(r: float, seeds: int, generations: int, compile: bool, observation: str = "reference_code",
        pop_size: int | None = None, marks: tuple[int, ...] = (), first_seed: int = 0,
        engine: str = "tables", ini: str | None = None, disable_prob: float | None = None,
        reward: dict | None = None, obs_state: str = "rates", restart_after: int | None = None):
    """Train `seeds` populations at R_min = r; yield a row of champion scores at each mark and the end.
    `disable_prob`: the config's `enabled_crossover_disable_prob` instead of the default's (prosky's
    engines only); `reward`: scenario fields (reward, w_u) to train on instead of the published code's;
    `obs_state`: the scenario's (``'current'``: the networks see the state after each move);
    `restart_after`: restart stagnant populations (`with_restarts`)."""
    scn = presets.reference_code(rmin=r, observation=observation, obs_state=obs_state, **(reward or {}))
    config = neat_config_for(scn, ini, pop_size=pop_size)
    if disable_prob is not None:
        if engine == "neat-python":
            raise ValueError("--disable-prob: neat-python breeds by its own rules")
        config = config.replace(genome={"enabled_crossover_disable_prob": disable_prob})
    if restart_after is not None:
        if engine == "neat-python":
            raise ValueError("--restart-after: for prosky's engines only")
        config = with_restarts(config, restart_after)
    bound = episode_bound_gbps(scn)
    t0 = time.perf_counter()
    seed_list = list(range(first_seed, first_seed + seeds))
    if engine == "neat-python":
        trainer = NeatPythonTrainer(scn, config, seed_list, compile, ini)
    else:
        trainer = NeatTrainer(scn, config, seed_list, compile=compile, engine=engine)
    for gen in sorted({m for m in marks if 0 < m < generations} | {generations}):
        stopped = None
        try:
            trainer.run(gen)
        except CompleteExtinctionException as e:  # the published max_stagnation ends long plateaus
            stopped = str(e)
        train_s = time.perf_counter() - t0
        episodes = [champion_episode(g, config, scn, "cpu") for g in trainer.champions()]
        rates = [e["sum_rate_gbps"] for e in episodes]
        mean = statistics.fmean(rates)
        yield {"rmin": r, "observation": observation, "obs_state": obs_state, "engine": engine,
               "config": ini or "published",
               "reward": scn.reward, "w_u": scn.w_u,
               "enabled_crossover_disable_prob": (None if engine == "neat-python"
                                                  else config.genome.enabled_crossover_disable_prob),
               "neat_python_version": (importlib.metadata.version("neat-python") if engine == "neat-python"
                                       else None),
               "pop_size": config.neat.pop_size, "restart_after": restart_after,
               "max_stagnation": config.stagnation.max_stagnation,
               "reset_on_extinction": config.neat.reset_on_extinction,
               "seeds": seeds,
               "first_seed": first_seed, "generations": gen, "rates": rates, "mean_gbps": mean,
               "steps_meeting_rmin": [e["steps_meeting_rmin"] for e in episodes],
               "std_gbps": statistics.pstdev(rates), "min_gbps": min(rates), "max_gbps": max(rates),
               "published_gbps": PUBLISHED.get(r), "episode_bound_gbps": bound,
               "mean_fraction_of_bound": mean / bound if bound else None, "train_s": train_s,
               "stopped_early": stopped or trainer.extinction_summary() or None,
               "all_stopped": stopped is not None, "generation_reached": trainer.generation,
               "generations_reached": trainer.generations_reached(),
               "stopped_seeds": sorted(seed_list[k] for k in trainer.extinct)}
        if stopped:
            return


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rmin", type=float, nargs="+", default=sorted(PUBLISHED))
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--generations", type=int, default=1000)
    ap.add_argument("--pop-size", type=int, default=None, help="default: the published config's 50")
    ap.add_argument("--marks", type=int, nargs="*", default=[], help="also score the champions here")
    ap.add_argument("--observation", choices=tuple(OBSERVATIONS), default="reference_code")
    ap.add_argument("--obs-state", choices=OBS_STATES, default="rates",
                    help="rates: the published observation, the state before each move; current: the "
                         "state after it")
    ap.add_argument("--engine", choices=(*ENGINES, "neat-python"), default="tables")
    ap.add_argument("--config", default=None, help="neat-python INI (default: the published config)")
    ap.add_argument("--disable-prob", type=float, default=None,
                    help="enabled_crossover_disable_prob (default: the trainer's, 0 for the published INI)")
    ap.add_argument("--reward", choices=("paper", "reference_code"), default=None,
                    help="train on this reward's form (default: the published code's, reference_code)")
    ap.add_argument("--w-u", type=float, default=None, help="its weight on the SE term (default 1)")
    ap.add_argument("--restart-after", type=int, default=None, metavar="N",
                    help="restart a population whose every species went N generations without improving")
    ap.add_argument("--no-compile", action="store_true")
    ap.add_argument("--out", default="runs/bench_quality.json")
    args = ap.parse_args()
    if args.disable_prob is not None and not 0.0 <= args.disable_prob <= 1.0:
        ap.error(f"--disable-prob: must be a probability in [0, 1] (got {args.disable_prob})")
    if args.disable_prob is not None and args.engine == "neat-python":
        ap.error("--disable-prob: neat-python breeds by its own rules; only for --engine tables|objects")
    if args.restart_after is not None and args.restart_after < 1:
        ap.error(f"--restart-after: must be an integer >= 1 (got {args.restart_after})")
    if args.restart_after is not None and args.engine == "neat-python":
        ap.error("--restart-after: for prosky's engines only (--engine tables|objects)")
    try:  # the INI and the options that change it, checked before the first row trains
        config = neat_config_for(presets.reference_code(observation=args.observation), args.config)
    except (OSError, ValueError) as e:
        ap.error(f"--config: {e}")
    if args.pop_size is not None:
        try:
            config = config.with_overrides({"NEAT": {"pop_size": args.pop_size}})
        except ValueError as e:
            ap.error(f"--pop-size: {e}")
    if args.restart_after is not None:
        try:
            with_restarts(config, args.restart_after)
        except ValueError as e:  # (an ArgumentError names --restart-after itself)
            ap.error(str(e))
    if args.w_u is not None and not 0 <= args.w_u <= MAX_REWARD_WEIGHT:  # False for NaN too
        ap.error(f"--w-u: must lie in [0, {MAX_REWARD_WEIGHT:g}] (got {args.w_u})")
    reward = {k: v for k, v in (("reward", args.reward), ("w_u", args.w_u)) if v is not None}
    torch.set_num_threads(1)
    rows = []
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    print(f"observation {args.observation}, obs_state {args.obs_state}, reward "
          f"{args.reward or 'reference_code'}{f', w_u {args.w_u:g}' if args.w_u is not None else ''}, "
          f"engine {args.engine}, seeds "
          f"{args.first_seed}-{args.first_seed + args.seeds - 1}")
    print("| r | pop | generations | mean Gbit/s | std | min | max | published | bound | mean/bound "
          "| train s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in args.rmin:
        for row in run(r, args.seeds, args.generations, not args.no_compile, args.observation, args.pop_size,
                       tuple(args.marks), args.first_seed, args.engine, args.config, args.disable_prob,
                       reward, args.obs_state, args.restart_after):
            rows.append(row)
            pub = row["published_gbps"] if row["published_gbps"] is not None else "-"
            early = len(row["stopped_seeds"])
            gens = (f"{row['generation_reached']} (stopped)" if row["all_stopped"]
                    else f"{row['generations']} ({early} stopped)" if early else row["generations"])
            print(f"| {r} | {row['pop_size']} | {gens} | {row['mean_gbps']:.3f} | "
                  f"{row['std_gbps']:.3f} | {row['min_gbps']:.3f} | {row['max_gbps']:.3f} | {pub} | "
                  f"{row['episode_bound_gbps']:.3f} | {row['mean_fraction_of_bound']:.4f} | "
                  f"{row['train_s']:.0f} |", flush=True)
            out.write_text(json.dumps({"rows": rows, "loadavg": os.getloadavg()}, indent=1))


if __name__ == "__main__":
    main()
