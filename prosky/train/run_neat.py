"""`prosky train neat`: build the run from CLI arguments, train, save champions and logs."""

from __future__ import annotations

import os
import statistics
import time
from pathlib import Path

import torch

from ..baselines.oracle import episode_bound_gbps
from ..cli import MAX_SEED
from ..errors import ArgumentError
from ..neat import CompleteExtinctionException
from ..neat.compile import compile_genome
from ..sim import UavNomaEnv, presets, rollout
from ..sim.observation import describe
from .allocator import keep_freed_memory
from .champion import champion_meta, draw_topology, save_module
from .checkpoint import read_checkpoint
from .evaluate import NonFiniteScores, champion_policy
from .neat_trainer import NeatTrainer, neat_config_for, with_restarts
from .reporting import ProgressReporter, TensorBoardReporter


def default_logdir(scenario_name: str, algo: str, seed: int) -> Path:
    """runs/<scenario>__<algo>__<seed>__<time>."""
    return Path("runs") / f"{scenario_name}__{algo}__{seed}__{time.strftime('%Y%m%d-%H%M%S')}"


#: Files that mark a folder as holding a training run.
RUN_FILES = ("checkpoint.pkl", "champion.pt", "champion.png")


def compile_mode(option: str, generations: int, checkpoint: dict | None = None) -> bool:
    """--compile on / off, or auto: on from 50 generations, where the compile pays off; a resumed run
    continues in its checkpoint's mode (compiled and eager evaluation round float32 differently, so
    only then does it end where the unbroken run would)."""
    if option == "auto" and checkpoint is not None and checkpoint.get("compile") is not None:
        return bool(checkpoint["compile"])
    return option == "on" or (option == "auto" and generations >= 50)


#: Bytes kept free under the file system's path limit for the names of the files a run writes in its
#: folder (an event file's name holds the time, the host name and the process id).
NAME_ROOM = 160


def _path_max(path: Path) -> int:
    """The file system's longest path at `path`'s nearest existing folder (4096 where not reported)."""
    at = path.absolute()
    while not os.path.isdir(at) and at != at.parent:
        at = at.parent
    try:
        limit = os.pathconf(at, "PC_PATH_MAX")
    except (OSError, ValueError):
        return 4096
    return limit if limit > 0 else 4096  # -1: no limit reported


def _check_logdir(logdir: Path, resume: str | None) -> None:
    """A --logdir must be a folder name the file system takes, with room for the files inside, and must
    not hold another run (its event files would mix with this one's in TensorBoard, its checkpoint and
    champion would pass for this run's), unless this run resumes that folder's run."""
    try:
        os.stat(logdir)  # (Path.exists() hides these errors from Python 3.14 on)
        exists = True
    except (FileNotFoundError, NotADirectoryError):
        exists = False
    except OSError as e:  # a name the file system refuses (a part of it too long), a folder we may not read
        raise ArgumentError(f"--logdir: cannot use {logdir} ({e.strerror or e})") from e
    if not exists and os.path.islink(logdir):  # (mkdir would say only "File exists")
        raise ArgumentError(f"--logdir: {logdir} is a symbolic link to {os.readlink(logdir)}, which does not "
                            f"exist; create that folder first, or give another --logdir")
    full, path_max = len(os.fsencode(logdir.absolute())), _path_max(logdir)
    if full + NAME_ROOM > path_max:
        raise ArgumentError(f"--logdir: {logdir} is {full} bytes long as a full path; the files a run "
                            f"writes in it need it at most {path_max - NAME_ROOM} (the file system's "
                            f"longest path is {path_max})")
    if not exists:
        return
    if not logdir.is_dir():
        raise ArgumentError(f"--logdir: {logdir} is a file, not a folder")
    held = [n for n in RUN_FILES if (logdir / n).exists()] + sorted(
        p.name for p in logdir.glob("events.out.tfevents.*"))
    if not held:
        return
    if resume and Path(resume).resolve().parent == logdir.resolve():
        return  # continuing that folder's own run
    shown = ", ".join(held[:4]) + (f" and {len(held) - 4} more" if len(held) > 4 else "")
    ck = logdir / "checkpoint.pkl"
    raise ArgumentError(f"--logdir: {logdir} already holds a run ({shown}); give a new folder"
                        + (f", or --resume {ck} to continue that run there" if ck.is_file() else ""))


def champion_episode(genome, config, scenario, device) -> dict:
    """One greedy episode of the compiled champion in a single env (float32, as exported); a
    NonFiniteScores where its network's scores are inf or NaN at some step."""
    env = UavNomaEnv(scenario, num_envs=1, device=device, seed=0)
    net = compile_genome(genome, config).to(device=device, dtype=torch.float32)
    return rollout(env, champion_policy(net, check_finite=True)).summary(0)


def _overflowing_config(flaw: str, logdir: Path, seed: int | None = None) -> ArgumentError:
    """The --config error for a champion whose float32 network gives non-finite scores (`flaw`)."""
    whose = "the champion's network" + (f" (seed {seed}'s)" if seed is not None else "")
    return ArgumentError(f"--config: {whose} {flaw} in float32, as champions are run and saved: the INI "
                         "lets its genes take values that float32 cannot hold or whose sums overflow it (see "
                         "the bias, response and weight init_mean, init_stdev, min_value and max_value); no "
                         f"champion was saved, the run's checkpoint and logs are in {logdir}")


def train_neat_from_args(args, scenario_from_args, device) -> dict:
    """Run `prosky train neat` from parsed arguments; returns the JSON summary of DESIGN.md."""
    t0 = time.perf_counter()
    scn = scenario_from_args(args)
    try:
        config = neat_config_for(scn, args.config)
    except (FileNotFoundError, ValueError) as e:
        raise ArgumentError(f"--config: {e}") from e
    if args.pop_size is not None:  # checked apart, so that the INI's own flaws are blamed on --config
        try:
            config = config.with_overrides({"NEAT": {"pop_size": args.pop_size}})
        except ValueError as e:
            raise ArgumentError(f"--pop-size: {e}") from e
    if args.restart_after is not None:
        config = with_restarts(config, args.restart_after)
    if args.seed < 0 or args.seed + args.seeds - 1 > MAX_SEED:  # --seeds is at fault where --seed fits
        option = "--seed" if not 0 <= args.seed <= MAX_SEED else "--seeds"
        raise ArgumentError(f"{option}: the seeds {args.seed}..{args.seed + args.seeds - 1} (--seed "
                            f"{args.seed}, --seeds {args.seeds}) must lie in [0, {MAX_SEED}]")
    seeds = list(range(args.seed, args.seed + args.seeds))
    if args.logdir is not None and not args.logdir.strip():
        raise ArgumentError(f"--logdir: must name a folder (got {args.logdir!r}); leave it out for "
                            f"runs/<scenario>__neat__<seed>__<time>")
    logdir = Path(args.logdir) if args.logdir is not None else default_logdir(scn.name, "neat", args.seed)
    _check_logdir(logdir, args.resume)  # before the seconds the bound, the checkpoint and the trainer take
    bound = episode_bound_gbps(scn)
    layouts, train_bound = None, bound
    if args.random_layouts:
        gen = torch.Generator().manual_seed(args.layout_seed or 0)
        layouts = presets.sample_layouts(scn, args.envs_per_genome, gen)  # [E, U, 2]
        bounds = [episode_bound_gbps(scn.replace(users=tuple(map(tuple, u.tolist())))) for u in layouts]
        train_bound = None if None in bounds else sum(bounds) / len(bounds)
    state = read_checkpoint(args.resume) if args.resume else None
    use_compile = compile_mode(args.compile, args.generations, state)
    if (args.processes or 1) > 1 and not use_compile:
        raise ArgumentError("--processes: more than 1 needs the compiled evaluation (--compile on, or "
                            "--compile auto with --generations >= 50)")
    kept = keep_freed_memory()  # before the trainer exists (and forks its workers)
    try:
        trainer = NeatTrainer(scn, config, seeds, args.envs_per_genome, device, compile=use_compile,
                              bound_gbps=train_bound, layouts=layouts, engine=args.engine,
                              processes=args.processes)
    except ValueError as e:
        if str(e).startswith("processes:"):  # the evaluator's rule, under the option's name
            raise ArgumentError(f"--{e}") from e
        raise
    if state is not None:
        trainer.load_state(state)
        if trainer.generation >= args.generations:
            raise ArgumentError(f"--generations: the checkpoint is at generation {trainer.generation}; "
                                f"ask for more than that to continue it")
    # everything is checked: only now create the run folder and its writers
    try:
        logdir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ArgumentError(f"--logdir: cannot create {logdir} ({e.strerror or e})") from e
    purge = trainer.generation + 1 if state is not None else None  # the steps logged past the checkpoint
    reporters = [TensorBoardReporter(logdir, purge), ProgressReporter("neat", disable=args.no_progress)]
    trainer.reporters = reporters
    hparams = {"scenario": scn.name, "power_dbm": scn.power_dbm, "rmin": scn.rmin, "reward": scn.reward,
               "w_r": scn.w_r, "w_s": scn.w_s, "w_u": scn.w_u, "observation": scn.observation,
               "obs_state": scn.obs_state, "seeds": seeds,
               "generations": args.generations, "pop_size": config.neat.pop_size,
               "envs_per_genome": args.envs_per_genome, "random_layouts": args.random_layouts,
               "config": str(args.config or "published"), "engine": args.engine,
               "enabled_crossover_disable_prob": config.genome.enabled_crossover_disable_prob,
               "max_stagnation": config.stagnation.max_stagnation,
               "reset_on_extinction": config.neat.reset_on_extinction,
               "device": str(device), "compile": use_compile, "processes": trainer.evaluator.processes,
               "episode_bound_gbps": bound, "kept_freed_memory": ",".join(kept) or "no"}
    for r in reporters:
        r.on_start(hparams, args.generations - trainer.generation)
    checkpoint = logdir / "checkpoint.pkl"
    stopped = None
    try:
        trainer.run(args.generations, args.checkpoint_every, checkpoint)
    except CompleteExtinctionException:
        pass  # every population stopped: said below, as when only some did
    neat, reached = config.neat, trainer.generations_reached()
    ended = (f"the run ended after {trainer.generation} of {args.generations} generations"
             if not trainer.running else f"the others ran on to generation {trainer.generation}")
    if trainer.extinct:
        stagnation = config.stagnation.max_stagnation
        stopped = (f"{trainer.extinction_summary()}: every species went max_stagnation = "
                   f"{stagnation} generations without improving and reset_on_extinction = "
                   f"{neat.reset_on_extinction}, so {'it' if len(trainer.extinct) == 1 else 'each'} stopped "
                   f"there and {ended}. The champions are in {logdir}; --restart-after N restarts such a "
                   f"population instead (as does a --config INI with reset_on_extinction = True, [NEAT]), "
                   f"and a larger max_stagnation ([DefaultStagnation]) trains it longer")
    solved = None
    if trainer.solved:  # neat-python's run ends there too: a finished run, not a failed one
        gens = sorted({reached[k] for k, p in enumerate(trainer.populations) if p.done})
        solved = (f"seed(s) {trainer.solved} reached the fitness threshold ({neat.fitness_criterion} "
                  f"fitness >= {neat.fitness_threshold}, [NEAT]) in generation{'s' if len(gens) > 1 else ''} "
                  f"{', '.join(map(str, gens))} of {args.generations}, where neat-python ends a run "
                  f"(no_fitness_termination = True trains on)" + ("" if trainer.extinct else f"; {ended}"))

    per_seed = []
    champions = trainer.champions()
    for k, (seed, genome, pop) in enumerate(zip(seeds, champions, trainer.populations, strict=True)):
        try:
            ep = champion_episode(genome, config, scn, device)
        except NonFiniteScores as e:  # the published INI's bounded genes cannot get here: a given INI's can
            if not args.config:
                raise
            raise _overflowing_config(str(e), logdir, seed if len(seeds) > 1 else None) from e
        why = trainer.extinct.get(k) or ("reached the fitness threshold" if pop.done else None)
        per_seed.append({"seed": seed, "fitness": genome.fitness, **ep, "generations": reached[k],
                         "stopped_early": why})
    best_i = max(range(len(per_seed)), key=lambda i: per_seed[i]["fitness"])
    best, genome = per_seed[best_i], champions[best_i]
    meta = champion_meta(scn, fitness=best["fitness"], seed=best["seed"], generation=best["generations"],
                         sum_rate_gbps=best["sum_rate_gbps"])
    try:
        champion = save_module(compile_genome(genome, config), logdir / "champion.pt", meta)
    except ValueError as e:  # the published INI's bounded genes cannot get here: a given INI's can
        flaw = str(e).removeprefix("module: ")
        if not (args.config and flaw.startswith("returns non-finite scores")):
            raise
        raise _overflowing_config(flaw, logdir) from e
    draw_topology(genome, config, logdir / "champion.png", input_names=describe(scn))
    rates = [s["sum_rate_gbps"] for s in per_seed]
    out = {
        "sum_rate_gbps": best["sum_rate_gbps"], "se_bps_hz": best["se_bps_hz"],
        "ee_gbit_per_joule": best["ee_gbit_per_joule"], "rates": best["rates"],
        "fitness": best["fitness"], "steps_meeting_rmin": best["steps_meeting_rmin"],
        "generations": trainer.generation, "seeds": seeds,
        "sum_rate_gbps_mean": statistics.fmean(rates),
        "sum_rate_gbps_std": statistics.pstdev(rates) if len(rates) > 1 else 0.0,
        "per_seed": per_seed, "episode_upper_bound_gbps": bound,
        "fraction_of_bound": best["sum_rate_gbps"] / bound if bound else None,
        "fraction_of_bound_mean": statistics.fmean(rates) / bound if bound else None,
        "env_steps": trainer.env_steps, "compiled": trainer.evaluator.compile, "champion": str(champion),
        "logdir": str(logdir),
        "checkpoint": str(trainer.last_checkpoint) if trainer.last_checkpoint else None,
        "wall_s": time.perf_counter() - t0,
        "evaluated_on": "the scenario's own layout" + (
            "; fitness is the mean over the training layouts" if args.random_layouts else ""),
        "stopped_early": "; ".join(x for x in (stopped, solved) if x) or None,
    }
    for r in reporters:
        r.on_end(out)
    if stopped:  # (with a solve beside it, both are said)
        raise RunStopped(out["stopped_early"], out)
    return out


class RunStopped(Exception):
    """Training ended before the requested generations; ``out`` is the summary of what was done."""

    def __init__(self, message: str, out: dict) -> None:
        super().__init__(message)
        self.out = out
