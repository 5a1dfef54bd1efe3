"""ProSky training: K NEAT populations x P genomes x E envs evaluated in one batched env."""

from __future__ import annotations

import gc
import math
import pickle
import time
from numbers import Real
from pathlib import Path

import torch

from ..atomic import write_atomic
from ..errors import MAX_SEED, ArgumentError, as_integer, check_count, check_flag
from ..neat import PUBLISHED_INI, CompleteExtinctionException, Config, ConfigError, Population
from ..neat.tables import RowsStack, TablePopulation
from ..sim import Scenario, UavNomaEnv
from ..sim.metrics import energy_efficiency, sum_rate_gbps
from ..sim.observation import obs_dim
from ..sim.scenario import check_scenario
from .checkpoint import checked_state, checkpoint_device, read_checkpoint
from .evaluator import PopulationEvaluator
from .reporting import TrainingReporter

ENGINES = {"tables": TablePopulation, "objects": Population}
"""NEAT engines: gene tables bred with numpy (the default), or the object engine (the reference, whose
stream follows neat-python's draw by draw). Same rules; a seed gives a different run in each."""

PUBLISHED_CODE_RULES = {"enabled_crossover_disable_prob": 0.0}
"""[DefaultGenome] values that make our engines breed as neat-python 0.92 (the only release of the
published code's time) did where neat-python 2.0 changed the rule: crossover draws a gene's `enabled`
50/50 like any attribute, with no p = 0.75 disabling after it. At R_min = 2 that rule alone lifts the
10-seed mean from 28.95 to 34.51 Gbit/s (benchmarks/MEASUREMENTS.md)."""


def neat_config_for(scenario: Scenario, ini: str | Path | None = None, pop_size: int | None = None) -> Config:
    """The NEAT config sized to the scenario's inputs and actions: ``ini`` read as written, or by
    default the published INI with ``PUBLISHED_CODE_RULES``, as the published code ran it. A
    ConfigError for a config of recurrent genomes (``feed_forward = False``): the trainer's networks
    are feed-forward."""
    check_scenario(scenario)
    if ini is not None and not str(ini).strip():
        raise ValueError(f"ini: must name an INI file, or be None for the published one, got {ini!r}")
    config = Config.from_ini(PUBLISHED_INI if ini is None else ini)
    if not config.genome.feed_forward:
        raise ConfigError("DefaultGenome", "feed_forward", "prosky trains and compiles feed-forward networks "
                          "only (got False)")
    overrides: dict = {"DefaultGenome": {}}
    if ini is None:
        overrides["DefaultGenome"].update(PUBLISHED_CODE_RULES)
    if config.genome.num_inputs != obs_dim(scenario) or config.genome.num_outputs != scenario.num_actions:
        overrides["DefaultGenome"].update(num_inputs=obs_dim(scenario), num_outputs=scenario.num_actions)
    if pop_size is not None:
        overrides["NEAT"] = {"pop_size": pop_size}
    return config.with_overrides(overrides)


def with_restarts(config: Config, after: int) -> Config:
    """``config`` with stagnant populations restarted: [DefaultStagnation] max_stagnation = ``after`` and
    [NEAT] reset_on_extinction = True, neat-python's own keys. A population whose every species has not
    improved for ``after`` generations starts afresh from the initial topology, as neat-python's does
    on complete extinction; the best genome ever seen (the champion) is kept across restarts."""
    check_count("restart_after", after)
    if config.stagnation.species_elitism > 0:
        raise ArgumentError(f"--restart-after: the config's species_elitism = "
                            f"{config.stagnation.species_elitism} ([DefaultStagnation]) keeps its best "
                            f"species from ever stagnating, so no population would restart; give an INI with "
                            f"species_elitism = 0, as the published one has")
    return config.with_overrides({"NEAT": {"reset_on_extinction": True},
                                  "DefaultStagnation": {"max_stagnation": after}})


class NeatTrainer:
    """Evolves `len(seeds)` independent populations on one scenario, all genomes in one batched env.

    Each generation: every population's `ask()`, one population forward per step for all
    K * P genomes x E envs, `num_steps` env steps, fitness = the mean per-step reward averaged over the
    genome's E envs, then every running population's `tell()`. Reporters get the tags of DESIGN.md. With
    `layouts` [E, U, 2] the e-th env of every genome serves layout e (training across layouts).
    `processes` is the evaluator's (`PopulationEvaluator`: None for its default). The env's one random
    stream is seeded with the first seed: where the scenario draws at random during an episode (a
    random LoS model), each population's draws depend on K and on its place among the seeds, so K
    populations batched are then not K separate runs (with LoS always, the presets', they are: tested).
    A population stops where neat-python's run of that seed would: when it goes extinct (every
    species stagnant, `reset_on_extinction` False) or reaches the fitness threshold (unless
    `no_fitness_termination`). It keeps its champion and is not bred again, and the others go on as
    they would alone: its last generation is evaluated again with theirs, so the batch keeps its shape
    (those results only enter the reported means, `env_steps` and SPS). The run ends when no
    population is left running; if every one went extinct, `step` raises
    `CompleteExtinctionException` naming every seed, and the trainer neither steps nor saves again.
    """

    def __init__(self, scenario: Scenario, config: Config, seeds: list[int], envs_per_genome: int = 1,
                 device: str | torch.device = "cpu", compile: bool = False, bound_gbps: float | None = None,
                 reporters: list[TrainingReporter] | None = None,
                 layouts: torch.Tensor | None = None, engine: str = "tables",
                 processes: int | None = None) -> None:
        if not isinstance(scenario, Scenario):
            raise TypeError(f"scenario: expected a prosky.sim.Scenario (presets.get(name), "
                            f"Scenario.from_dict(d)), got {type(scenario).__name__}")
        if not isinstance(config, Config):
            raise TypeError(f"config: expected a prosky.neat.Config (neat_config_for(scenario, ini) sizes an "
                            f"INI to the scenario), got {type(config).__name__}")
        if engine not in ENGINES:
            raise ValueError(f"engine: must be one of {', '.join(ENGINES)}, got {engine!r}")
        if bound_gbps is not None and (isinstance(bound_gbps, bool) or not isinstance(bound_gbps, Real)
                                       or not math.isfinite(bound_gbps) or bound_gbps <= 0):
            raise ValueError(f"bound_gbps: must be None or a finite number > 0 (the episode bound that "
                             f"charts/fraction_of_bound divides by), got {bound_gbps!r}")
        bound_gbps = None if bound_gbps is None else float(bound_gbps)
        try:
            seeds = list(seeds)
        except TypeError:
            raise ValueError(f"seeds: must be one or more integers >= 0 (a list), got {seeds!r}") from None

        def seed_ok(s) -> bool:
            return as_integer(s) is not None and 0 <= s <= MAX_SEED

        if not seeds or not all(seed_ok(s) for s in seeds):
            raise ValueError(f"seeds: must be one or more integers in [0, 2^63 - 1], got {seeds!r}")
        if len(set(seeds)) < len(seeds):
            raise ValueError(f"seeds: must differ (a repeated seed evolves the same population twice), got "
                             f"{seeds!r}")
        check_count("envs_per_genome", envs_per_genome)
        check_flag("compile", compile)
        if layouts is not None and not isinstance(layouts, torch.Tensor):
            raise ValueError(f"layouts: must be a tensor [envs_per_genome, users, 2], got "
                             f"{type(layouts).__name__}")
        sized = (config.genome.num_inputs, config.genome.num_outputs)
        if sized != (obs_dim(scenario), scenario.num_actions):
            raise ValueError(f"config: its genomes have {sized[0]} inputs and {sized[1]} outputs, the "
                             f"scenario {scenario.name!r} {obs_dim(scenario)} observations and "
                             f"{scenario.num_actions} actions (neat_config_for(scenario) sizes one to it)")
        self.scenario, self.config, self.seeds = scenario, config, [int(s) for s in seeds]
        self.envs_per_genome, self.engine = envs_per_genome, engine
        self.populations = [ENGINES[engine](config, seed=s) for s in self.seeds]
        self.pop_size = config.neat.pop_size
        n_genomes = self.pop_size * len(self.seeds)
        users = None
        if layouts is not None:  # env g * E + e of every genome g sees layout e
            want = [envs_per_genome, scenario.num_users, 2]
            if list(layouts.shape) != want:
                raise ValueError(f"layouts: must have shape {want} (one layout of the scenario's "
                                 f"{scenario.num_users} users per env of a genome), got "
                                 f"{list(layouts.shape)}")
            users = layouts.repeat(n_genomes, 1, 1)  # [N * E, U, 2]
        self.layouts = layouts
        self.env = UavNomaEnv(scenario, num_envs=n_genomes * envs_per_genome, device=device,
                              seed=self.seeds[0], users=users)
        self.evaluator = PopulationEvaluator(self.env, config, n_genomes, envs_per_genome, compile=compile,
                                             processes=processes)
        self.bound_gbps = bound_gbps
        self.reporters = list(reporters or [])
        self.env_steps = 0
        self.extinct: dict[int, str] = {}
        """Index -> why, of the populations whose every species stagnated (the generation they stopped in)."""
        self._frozen: dict[int, tuple] = {}  # index -> (genomes, sizes, species) of an extinct one's last
        self.history: list[dict] = []
        self.last_checkpoint: Path | None = None
        """The checkpoint this trainer last wrote (None before its first `save`)."""

    @property
    def generation(self) -> int:
        """Generations evaluated and bred: those of the populations still running (of the last one to
        stop, once all have); a population that reached its fitness threshold, or went extinct, counts
        the generation that did it, which it does not breed from."""
        return max(self.generations_reached())

    def generations_reached(self) -> list[int]:
        """Each population's generations, in seed order: fewer for one that stopped early."""
        return [p.generation + int(self._stopped(k)) for k, p in enumerate(self.populations)]

    def _stopped(self, k: int) -> bool:
        return k in self.extinct or self.populations[k].done

    @property
    def running(self) -> bool:
        """Whether some population is still bred (neither extinct nor solved)."""
        return not all(self._stopped(k) for k in range(len(self.populations)))

    @property
    def solved(self) -> list[int]:
        """The seeds whose population reached the config's fitness threshold (unless
        ``no_fitness_termination``): as neat-python's `Population.run` does, that population stops
        there."""
        return [s for s, p in zip(self.seeds, self.populations, strict=True) if p.done]

    def extinction_summary(self) -> str:
        """'seed S: why; ...' for the populations that went extinct, in seed order ('' if none)."""
        return "; ".join(f"seed {self.seeds[k]}: {self.extinct[k]}" for k in sorted(self.extinct))

    @property
    def all_extinct(self) -> bool:
        return len(self.extinct) == len(self.populations)

    def step(self) -> dict:
        """Evaluate and reproduce one generation; returns its metrics."""
        if not self.running:
            solved = f"seed(s) {self.solved} reached the fitness threshold" if self.solved else ""
            why = "; ".join(x for x in (self.extinction_summary(), solved) if x)
            how = "went extinct" if self.all_extinct else "stopped"
            raise RuntimeError(f"NeatTrainer.step: every population {how} ({why}); the run is over")
        t0 = time.perf_counter()
        # each population's generation to evaluate: (genomes, sizes, species count), a stopped one's kept
        views = [self._frozen[k] if k in self._frozen else (pop.ask(), pop.sizes(), len(pop.species.species))
                 for k, pop in enumerate(self.populations)]
        per_pop, sizes, species = (list(x) for x in zip(*views, strict=True))
        if self.engine == "tables":
            genomes = per_pop[0] if len(per_pop) == 1 else RowsStack(per_pop)
        else:
            genomes = [g for gs in per_pop for g in gs]
        fitness, mean_se = self.evaluator.evaluate(genomes)  # [K * P], [K * P] summed SE per step
        fitness_l = fitness.tolist()
        P = self.pop_size
        rates = sum_rate_gbps(mean_se, self.scenario).tolist()
        best_rate = []
        last: CompleteExtinctionException | None = None
        for k, pop in enumerate(self.populations):
            f = fitness_l[k * P : (k + 1) * P]
            r = rates[k * P : (k + 1) * P]
            best_rate.append(r[max(range(P), key=f.__getitem__)])
            if self._stopped(k):  # its genomes were evaluated again, not to be bred from
                continue
            try:
                pop.tell(f)
            except CompleteExtinctionException as e:  # (an object-engine population is empty now)
                self.extinct[k] = str(e)
                self._frozen[k] = views[k]
                last = e
        dt = time.perf_counter() - t0
        steps = self.env.num_envs * self.scenario.num_steps
        self.env_steps += steps
        metrics = self._metrics(fitness_l, best_rate, sizes, species, steps / dt)
        self.history.append(metrics)
        for r in self.reporters:
            r.on_metrics(self.generation, metrics)
        if last is not None and self.all_extinct:  # the generation is recorded; the run is over
            raise CompleteExtinctionException(self.extinction_summary()) from last
        return metrics

    def _metrics(self, fitness: list[float], best_rate: list[float], sizes: list, species: list[int],
                 sps: float) -> dict:
        """Tagged scalars; with K > 1 populations the mean over populations (a stopped one's last
        generation included). ``sizes``: each population's (node genes, enabled connections) per genome;
        ``species``: each one's species count."""
        P, K = self.pop_size, len(self.populations)
        best = [max(fitness[k * P : (k + 1) * P]) for k in range(K)]
        rate = sum(best_rate) / K
        nodes = [n for ns, _ in sizes for n in ns]
        enabled = [c for _, cs in sizes for c in cs]
        m = {
            "charts/best_fitness": sum(best) / K,
            "charts/mean_fitness": sum(fitness) / len(fitness),
            "charts/sum_rate_gbps": rate,
            "charts/ee_gbit_per_joule": energy_efficiency(rate, self.scenario),
            "charts/SPS": sps,
            "neat/species": sum(species) / K,
            "neat/mean_nodes": sum(nodes) / len(nodes),
            "neat/mean_connections": sum(enabled) / len(enabled),
        }
        if self.bound_gbps:
            m["charts/fraction_of_bound"] = rate / self.bound_gbps
        return m

    def run(self, generations: int, checkpoint_every: int = 0,
            checkpoint_path: str | Path | None = None) -> None:
        """Run until `generations` generations have completed in total (resumed runs included), or until
        no population is left running (each one extinct or `solved`).

        After the first generation the objects alive then (torch.compile's graphs among them) are moved
        out of the cyclic garbage collector's reach with `gc.freeze()` for the rest of the run: otherwise
        every full collection re-scans them, a pause of 0.1-0.3 s every few generations.
        """
        check_count("generations", generations, low=0)
        check_count("checkpoint_every", checkpoint_every, low=0)
        frozen = False
        try:
            while self.generation < generations and self.running:
                self.step()
                if not frozen:
                    gc.collect()
                    gc.freeze()
                    frozen = True
                if checkpoint_path and checkpoint_every and self.generation % checkpoint_every == 0:
                    self.save(checkpoint_path)
        finally:
            if frozen:
                gc.unfreeze()
        if checkpoint_path:
            self.save(checkpoint_path)

    def champions(self) -> list:
        """Best genome ever seen by each population."""
        return [p.best_genome for p in self.populations]

    # ---- checkpoints -----------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Atomically write the populations (with RNG state), env seed, history, evaluation mode, device,
        and the populations that went extinct with their last generation. Refused once every population
        went extinct: there is nothing to resume."""
        if self.all_extinct:
            raise RuntimeError(f"NeatTrainer.save: every population went extinct; a checkpoint of this "
                               f"trainer would not resume ({self.extinction_summary()})")
        state = {"scenario": self.scenario.to_dict(), "seeds": self.seeds,
                 "extinct": self.extinct, "frozen": self._frozen,
                 "envs_per_genome": self.envs_per_genome, "env_steps": self.env_steps,
                 "history": self.history, "env_rng": self.env.generator.get_state(),
                 "populations": self.populations, "layouts": self.layouts,
                 "compile": self.evaluator.compile, "device": self.env.device.type}
        self.last_checkpoint = write_atomic(path, lambda p: p.write_bytes(pickle.dumps(state)))
        return self.last_checkpoint

    def load_state(self, checkpoint: str | Path | dict) -> None:
        """Continue from a checkpoint written by `save` (a path, or `read_checkpoint`'s dict): scenario,
        seeds, layouts, engine, NEAT config, device type and evaluation mode must match, or an
        ArgumentError names every one that differs (the first named leads the message)."""
        state = (checked_state(checkpoint, "the state given") if isinstance(checkpoint, dict)
                 else read_checkpoint(checkpoint))
        problems = self._resume_problems(state)
        if problems:
            raise ArgumentError("; also ".join(problems))
        self.populations = state["populations"]
        self.extinct, self._frozen = dict(state.get("extinct", {})), dict(state.get("frozen", {}))
        self.env.generator.set_state(state["env_rng"])
        self.env_steps, self.history = state["env_steps"], state["history"]

    def _resume_problems(self, state: dict) -> list[str]:
        """Why this trainer cannot continue `state`'s run: one message per thing that differs, each
        beginning with the option that sets it."""
        out = []
        if state["envs_per_genome"] != self.envs_per_genome:
            out.append(f"--resume: the checkpoint has {state['envs_per_genome']} envs per genome, this run "
                       f"{self.envs_per_genome}")
        if type(state["populations"][0]) is not type(self.populations[0]):
            engine = next((k for k, v in ENGINES.items() if type(state["populations"][0]) is v), "?")
            out.append(f"--resume: the checkpoint was made with --engine {engine}, this run uses --engine "
                       f"{self.engine}")
        differ = _run_differences(state, self)
        if differ:
            out.append(f"--resume: the checkpoint's run differs from this one (checkpoint -> this run: "
                       f"{'; '.join(differ)})")
        if state["populations"][0].config != self.config:
            diff = "; ".join(state["populations"][0].config.differences(self.config))
            out.append(f"--resume: the checkpoint's NEAT config (--config / --pop-size / --restart-after) "
                       f"differs from this run's (checkpoint -> this run: {diff})")
        ran_on, here = checkpoint_device(state), self.env.device.type
        if ran_on != here:
            out.append(f"--device: the checkpoint's generations ran on {ran_on}, this run's device is "
                       f"{here}; its env's random stream is a {ran_on} generator's and {here} rounds "
                       f"float32 differently, so it would not continue that run (resume it with --device "
                       f"{ran_on})")
        compiled = state.get("compile")  # absent in checkpoints written before it was recorded
        if compiled is not None and compiled != self.evaluator.compile:
            how, option = {True: ("compiled", "on"), False: ("eagerly", "off")}[compiled]
            out.append(f"--compile: the checkpoint's generations were evaluated {how}, this run would not; "
                       f"the two round float32 differently, so it would not continue that run exactly "
                       f"(--compile {option}, or auto, follows the checkpoint)")
        return out


def _run_differences(state: dict, trainer: NeatTrainer) -> list[str]:
    """What differs between a checkpoint's run and `trainer`'s: scenario fields, seeds, layouts."""
    try:
        theirs = Scenario.from_dict(state["scenario"])
    except (TypeError, ValueError) as e:
        return [f"an unreadable scenario ({e})"]
    out = [f"scenario {d}" for d in theirs.differences(trainer.scenario)]
    if state["seeds"] != trainer.seeds:
        out.append(f"seeds (--seed / --seeds): {state['seeds']} -> {trainer.seeds}")
    layouts = state.get("layouts")
    if (layouts is None) != (trainer.layouts is None):
        kind = {True: "the scenario's", False: "random"}
        out.append(f"training layouts (--random-layouts): {kind[layouts is None]} -> "
                   f"{kind[trainer.layouts is None]}")
    elif layouts is not None and not torch.equal(layouts, trainer.layouts):
        out.append("the random training layouts (--layout-seed)")
    return out

