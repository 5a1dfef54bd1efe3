"""The `prosky` command: train, evaluate and benchmark from the shell."""

from __future__ import annotations

import argparse
import contextlib
import errno
import json
import math
import os
import re
import sys
import time
from pathlib import Path

from .atomic import write_target
from .errors import MAX_SEED, ArgumentError, StdoutError  # MAX_SEED: --seed, --seeds' last, --layout-seed

#: Scenario field -> the CLI option that sets it (so errors name the option the user typed).
FIELD_OPTIONS = {"power_dbm": "--power-dbm", "rmin": "--rmin", "users": "--num-users",
                 "scenario": "--scenario", "num_users": "--num-users",
                 "observation": "--observation", "obs_state": "--obs-state", "reward": "--reward",
                 "w_r": "--w-r", "w_s": "--w-s", "w_u": "--w-u"}

#: Scenario.MAX_REWARD_WEIGHT as the help shows it (a literal: importing prosky.sim here would import
#: torch before every --help; tests/test_cli.py checks the two agree).
REWARD_WEIGHT_RANGE_TEXT = "1e+06"
#: Scenario's POWER_DBM_RANGE as the help shows it (a literal, as above; checked by the same test).
POWER_DBM_RANGE_TEXT = "[-100, 100]"

#: The reward options: scenario field -> (option, help).
REWARD_OPTIONS = {
    "w_r": ("--w-r", "reward weight on the sum SE when every user meets R_min (default: the scenario's)"),
    "w_s": ("--w-s", "reward per user that meets R_min (default: the scenario's)"),
    "w_u": ("--w-u", "reward weight on the unsatisfied users' SE (--reward paper) or on every user's SE "
                     "(reference_code) (default: the scenario's; with --reward paper, w_u R_min above w_s "
                     "pays a user just under R_min more than one that meets it)"),
}


class CliError(Exception):
    """A bad argument: printed as 'prosky: error: ...' with exit status 2."""


def finite_float(text: str) -> float:
    """argparse type: a finite float."""
    try:
        v = float(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from e
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return v


#: Largest count (generations, genomes, envs, steps, ...): torch's and numpy's sizes take 64 bits, and a
#: count past them fails deep inside either with an overflow instead of a message.
MAX_COUNT = 2**63 - 1

def int_at_least(low: int):
    """argparse type: an integer in [low, MAX_COUNT]."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError as e:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from e
        if v < low:
            raise argparse.ArgumentTypeError(f"must be >= {low}, got {v}")
        if v > MAX_COUNT:
            raise argparse.ArgumentTypeError(f"must lie in [{low}, {MAX_COUNT}] (64 bits), got {v}")
        return v

    return parse


positive_int, nonneg_int = int_at_least(1), int_at_least(0)


def seed_int(text: str) -> int:
    """argparse type: a seed, an integer in [0, MAX_SEED]."""
    v = nonneg_int(text)
    if v > MAX_SEED:
        raise argparse.ArgumentTypeError(f"must lie in [0, {MAX_SEED}], got {v}")
    return v


def thread_count(text: str) -> int:
    """argparse type: torch threads, from 1 to this machine's CPU count (torch crashes far above it)."""
    v, cpus = positive_int(text), os.cpu_count() or 1
    if v > cpus:
        raise argparse.ArgumentTypeError(f"must lie in [1, {cpus}] (this machine's CPUs), got {v}")
    return v


def _common(p: argparse.ArgumentParser, scenario_default: str | None = "reference_code",
            scenario_help: str = "preset name: reference_code, paper or random_layout") -> None:
    p.add_argument("--scenario", default=scenario_default, help=scenario_help)
    p.add_argument("--power-dbm", type=finite_float, default=None,
                   help=f"transmit power P_T, dBm, in {POWER_DBM_RANGE_TEXT} (default: the scenario's)")
    p.add_argument("--rmin", type=finite_float, default=None, help="minimum SE R_min/W, bit/s/Hz (>= 0)")
    p.add_argument("--reward", choices=("paper", "reference_code"), default=None,
                   help="the reward's form (default: the scenario's): paper, the paper's equation (SE of "
                        "the unsatisfied users only), or reference_code, the published code's (every "
                        "user's SE); a given policy's sum rate, bound and steps meeting R_min do not depend "
                        "on it, what training finds does")
    for option, text in REWARD_OPTIONS.values():
        p.add_argument(option, type=finite_float, default=None,
                       help=f"{text}; in [0, {REWARD_WEIGHT_RANGE_TEXT}]")
    p.add_argument("--num-users", type=positive_int, default=None,
                   help="users (random_layout only; default 4)")
    p.add_argument("--layout-seed", type=seed_int, default=None,
                   help="layout seed (random_layout, and train neat --random-layouts; default 0)")
    p.add_argument("--device", default="cpu", help="torch device, e.g. cpu or cuda")
    p.add_argument("--threads", type=thread_count, default=1,
                   help="torch intra-op threads (1 is fastest for the small per-step ops here)")
    p.add_argument("--json", action="store_true", help="print one JSON object as the last line of stdout")


class Parser(argparse.ArgumentParser):
    """argparse's parser, taking every negative number as an option's value: 1e3's and inf's forms too
    (argparse reads ``--rmin -inf`` or ``--rmin -nan`` as an option, "expected one argument", and before
    Python 3.13 ``--power-dbm -1e300`` as well, so the value's own rule went unsaid)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\.?\d|inf(inity)?$|nan$)", re.IGNORECASE)


def build_parser() -> argparse.ArgumentParser:
    """The argparse tree of every subcommand."""
    parser = Parser(prog="prosky", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    train = sub.add_parser("train", help="train a policy").add_subparsers(dest="algo", required=True)
    neat = train.add_parser("neat", help="evolve ProSky networks with NEAT")
    _common(neat)
    neat.add_argument("--generations", type=positive_int, default=1000,
                      help="total generations (a resumed run continues up to this count)")
    neat.add_argument("--pop-size", type=positive_int, default=None, help="default: the config's pop_size")
    neat.add_argument("--seed", type=int, default=0)
    neat.add_argument("--seeds", type=positive_int, default=1,
                      help="K independent populations (seeds seed..seed+K-1) in one batched evaluation")
    neat.add_argument("--observation", default=None,
                      help="the networks' inputs (default: the scenario's; reference_code: the published "
                           "11 raw numbers, paper: the per-user state scaled to O(1))")
    neat.add_argument("--obs-state", choices=("rates", "current"), default=None,
                      help="which state the inputs show (default: the scenario's; rates: the state the "
                           "step's rates used, under reference_code's timing the one before the move, as "
                           "the published code does; current: the state after the move)")
    neat.add_argument("--config", default=None,
                      help="neat-python INI, read as written but for num_inputs / num_outputs, which "
                           "the scenario sets (the INI must still give them, as neat-python's must; "
                           "default: the published config, bred as the published code's neat-python 0.92 "
                           "bred it: enabled_crossover_disable_prob = 0)")
    neat.add_argument("--restart-after", type=positive_int, default=None, metavar="N",
                      help="restart a population afresh once its every species has gone N generations "
                           "without improving, keeping its champion (sets the config's max_stagnation = N "
                           "and reset_on_extinction = True; default: the config's, the published 1000 "
                           "and False, under which such a population stops)")
    neat.add_argument("--engine", choices=("tables", "objects"), default="tables",
                      help="NEAT engine: gene tables bred with numpy (fast), or the object engine (the "
                           "reference, drawing random numbers as neat-python does); same rules, so a "
                           "seed gives a different but equally distributed run in each")
    neat.add_argument("--envs-per-genome", type=positive_int, default=1,
                      help="E envs per genome; fitness is the mean over them")
    neat.add_argument("--random-layouts", action="store_true",
                      help="give each of the E envs its own random user layout (seeded by --layout-seed)")
    neat.add_argument("--logdir", default=None,
                      help="a new folder, or the folder of the run that --resume continues (default "
                           "runs/<scenario>__neat__<seed>__<time>)")
    neat.add_argument("--checkpoint-every", type=nonneg_int, default=100, help="0: only at the end")
    neat.add_argument("--resume", default=None, help="a checkpoint file written by an earlier run")
    neat.add_argument("--compile", choices=("auto", "on", "off"), default="auto",
                      help="torch.compile the fused evaluation (auto: on from 50 generations, where "
                           "the seconds it takes to compile pay off; a resumed run keeps its checkpoint's "
                           "mode, since the two round float32 differently)")
    neat.add_argument("--processes", type=positive_int, default=None,
                      help="processes of the compiled CPU evaluation (default: 2 from 100 genomes with 2 "
                           "usable cores and --threads 1, else 1); the numbers do not depend on it")
    neat.add_argument("--no-progress", action="store_true", help="no tqdm bar")

    ev = sub.add_parser("evaluate", help="evaluate a baseline, the oracle or a champion")
    evs = ev.add_subparsers(dest="what", required=True)
    for name, text in (("soa", "the model-based baseline"),
                       ("oracle", "the exact optimum and episode bound")):
        _common(evs.add_parser(name, help=text))
    model = evs.add_parser("model", help="run a champion TorchScript file for one episode")
    model.add_argument("champion", help="CHAMPION.pt written by prosky train")
    _common(model, scenario_default=None,
            scenario_help="preset name (reference_code, paper or random_layout) to run the champion on, "
                          "with the inputs it was trained on: its --observation layout, showing the same "
                          "state (before or after each move) as in training (default: its stored "
                          "scenario)")
    model.add_argument("--trace", default=None, help="write the episode's actions and per-step SE as JSON")

    bench = sub.add_parser("bench", help="quick env throughput: env steps/s of random actions on "
                                         "reference_code")
    bench.add_argument("--num-envs", type=positive_int, nargs="+", default=[50, 500, 5000],
                       help="batch sizes to time, one after another (default: 50 500 5000)")
    bench.add_argument("--steps", type=int_at_least(2), default=100,
                       help="steps a batch size, the first untimed (default: 100)")
    bench.add_argument("--device", default="cpu", help="torch device, e.g. cpu or cuda")
    bench.add_argument("--threads", type=thread_count, default=1, help="torch intra-op threads")
    bench.add_argument("--json", action="store_true", help="print one JSON object as the last line of stdout")
    return parser


def scenario_from_args(args: argparse.Namespace, name: str | None = None, base=None):
    """The Scenario named by --scenario (or `base`) with --power-dbm, --rmin, the reward options and
    train neat's input options (--observation, --obs-state) applied."""
    from .sim import presets

    overrides = {}
    for field in ("power_dbm", "rmin", "reward", *REWARD_OPTIONS, "observation", "obs_state"):
        if getattr(args, field, None) is not None:
            overrides[field] = getattr(args, field)
    name = name or args.scenario
    if base is None and name not in presets.PRESETS:
        raise CliError(f"argument --scenario: unknown scenario {name!r}; known: {sorted(presets.PRESETS)}")
    layouts = name == "random_layout" and base is None
    hint = ""  # a stored scenario (evaluate model) runs as stored: another layout needs --scenario
    if base is not None:
        hint = (" (the champion's stored layout runs as it is; give --scenario random_layout with "
                "--num-users and --layout-seed for another)" if base.name.startswith("random_layout")
                else " (give --scenario random_layout)")
    if args.num_users is not None and not layouts:
        raise CliError("argument --num-users: only the random_layout scenario takes it" + hint)
    if args.layout_seed is not None and not (layouts or getattr(args, "random_layouts", False)):
        raise CliError("argument --layout-seed: only the random_layout scenario"
                       + (" and train neat --random-layouts take it" if hasattr(args, "random_layouts")
                          else " takes it") + hint)
    try:
        if base is not None:
            return base.replace(**overrides)
        if name == "random_layout":
            return presets.random_layout(seed=args.layout_seed or 0, num_users=args.num_users or 4,
                                         **overrides)
        return presets.get(name, **overrides)
    except ValueError as e:
        raise CliError(_name_option(str(e))) from e


def _name_option(msg: str) -> str:
    field = msg.split(":", 1)[0].strip()
    opt = FIELD_OPTIONS.get(field)
    return f"argument {opt}: {msg}" if opt else msg


def _device(text: str):
    from .devices import checked_device

    try:
        return checked_device(text)
    except ValueError as e:  # "device: ..."
        raise CliError(f"argument --{e}") from e


def _check_writable(path: Path, option: str) -> None:
    """CliError naming `option` unless a file can be written at `path` (before any work is done)."""
    try:
        os.stat(path)  # (Path.exists() hides these errors from Python 3.14 on)
    except (FileNotFoundError, NotADirectoryError):
        pass
    except OSError as e:  # a name the file system refuses (a part of it too long), a folder we may not read
        raise CliError(f"argument {option}: cannot write {path} ({e.strerror or e})") from e
    if path.is_dir():
        raise CliError(f"argument {option}: {path} is a folder; give a file name")
    target, atomic = write_target(path)  # (a link's target; a device or FIFO is written in place)
    if not atomic:
        if not os.access(target, os.W_OK):
            raise CliError(f"argument {option}: cannot write {path}: {target} is not writable")
        return
    parent = target.parent
    if not parent.is_dir():
        raise CliError(f"argument {option}: cannot write {path}: no folder {parent}")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise CliError(f"argument {option}: cannot write {path}: folder {parent} is not writable")


def cmd_evaluate(args: argparse.Namespace) -> dict:
    """`prosky evaluate soa|oracle|model`."""
    t0 = time.perf_counter()
    device = _device(args.device)
    if args.what == "model":
        from .train.evaluate import ScenarioMismatch, evaluate_champion, with_champion_inputs

        if args.trace is not None:
            _check_writable(Path(args.trace), "--trace")
            if Path(args.trace).resolve() == Path(args.champion).resolve():
                raise CliError(f"argument --trace: {args.trace} is the champion file itself; give another "
                               "name")

        def scenario(stored):
            if not args.scenario:
                return scenario_from_args(args, base=stored)
            # another preset, with the champion's inputs, so that they mean what they meant in training
            # (the preset's own layout, where another, has another size; another obs_state, or the same
            # one under another timing, would feed the same numbers a move apart)
            target = scenario_from_args(args)
            try:
                return with_champion_inputs(target, stored)
            except ValueError as e:  # a ScenarioMismatch, or the target refusing the champion's inputs
                raise CliError(f"argument --scenario: {e}") from e

        try:
            out = evaluate_champion(args.champion, scenario, device=device, trace=args.trace)
        except ScenarioMismatch as e:  # the stored scenario matches its champion (load_champion checks)
            raise CliError(f"argument --scenario: {e}") from e
        except ArgumentError as e:  # the champion file's flaws ("champion: ..."), the trace's ("trace: ...")
            raise CliError(f"argument {'--' if str(e).startswith('trace:') else ''}{e}") from e
    else:
        scn = scenario_from_args(args)
        if args.what == "soa":
            from .baselines.oracle import fraction_of_bound
            from .baselines.soa import soa

            out = soa(scn)
            out["fraction_of_bound"] = fraction_of_bound(scn, out["sum_rate_gbps"])
        else:
            from .baselines.oracle import evaluate as evaluate_oracle

            out = evaluate_oracle(scn)
    out["wall_s"] = time.perf_counter() - t0
    return out


def cmd_train(args: argparse.Namespace) -> dict:
    """`prosky train neat`."""
    from .train.run_neat import train_neat_from_args

    try:
        return train_neat_from_args(args, scenario_from_args, _device(args.device))
    except ArgumentError as e:  # "--option: ..."; any other error is the library's, with its traceback
        raise CliError(f"argument {e}") from e


def cmd_bench(args: argparse.Namespace) -> dict:
    """`prosky bench`: env-steps/s of random actions at a few batch sizes."""
    import torch

    from .sim import UavNomaEnv, presets

    t_start = time.perf_counter()
    dev = _device(args.device)
    scn = presets.reference_code()
    rows = []
    for b in args.num_envs:
        env = UavNomaEnv(scn, num_envs=b, device=dev, seed=0)
        env.reset()
        acts = torch.randint(0, env.num_actions, (args.steps, b), device=dev)
        env.step(acts[0])
        t0 = time.perf_counter()
        for t in range(1, args.steps):
            env.step(acts[t])
        if dev.type == "cuda":
            torch.cuda.synchronize()
        dt = time.perf_counter() - t0
        rows.append({"num_envs": b, "env_steps_per_s": b * (args.steps - 1) / dt})
    return {"bench": rows, "threads": torch.get_num_threads(), "env_steps": sum(args.num_envs) * args.steps,
            "wall_s": time.perf_counter() - t_start}


def _print_human(out: dict) -> None:
    for k, v in out.items():
        if isinstance(v, float):
            print(f"{k}: {v:.6g}")
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            print(f"{k}:")
            for row in v:
                print("  " + ", ".join(f"{a}={b:.6g}" if isinstance(b, float) else f"{a}={b}"
                                       for a, b in row.items()))
        else:
            print(f"{k}: {v}")


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `prosky` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    import torch

    torch.set_num_threads(args.threads)
    from .train.run_neat import RunStopped
    from .train.worker import WorkerError

    handlers = {"evaluate": cmd_evaluate, "train": cmd_train, "bench": cmd_bench}
    stopped = None
    try:
        out = handlers[args.command](args)
    except CliError as e:
        parser.exit(2, f"prosky: error: {e}\n")
    except StdoutError as e:  # (a trace written on stdout)
        why = _stdout_failure(e)
        parser.exit(1, why and f"prosky: error: {why}\n")
    except (OSError, WorkerError) as e:  # not an argument's fault (a full disk, a killed worker process)
        parser.exit(1, f"prosky: error: {e}\n")
    except (MemoryError, RuntimeError, TypeError) as e:
        why = _memory_failure(e)
        if why is None:
            raise
        parser.exit(1, f"prosky: error: out of memory ({why}); a smaller run (fewer envs, genomes, steps "
                       "or users) needs less\n")
    except RunStopped as e:  # the summary of what was done still goes out, then a non-zero exit
        out, stopped = e.out, str(e)
    text = None
    if args.json:
        try:
            text = json.dumps(out, default=_json_default, allow_nan=False)
        except ValueError as e:  # a NaN or inf result is a bug, never valid JSON output
            parser.exit(1, f"prosky: error: non-finite value in the result ({e})\n")
    unwritten = _write_result(out, text)
    said = "; ".join(x for x in (stopped, unwritten) if x)
    if stopped or unwritten is not None:
        parser.exit(1, said and f"prosky: error: {said}\n")
    return 0


def _write_result(out: dict, text: str | None) -> str | None:
    """Print the result (`text`, its JSON, or else `out` for people); None once it is out, else why it
    is not: '' where stdout's reader went away (`prosky ... | head`: nothing more to say to anyone)."""
    if sys.stdout is None:  # (Python's stdout where the shell closed it, `>&-`)
        return "stdout is closed: the result was not written"
    try:
        if text is not None:
            print(text)
        else:
            _print_human(out)
        sys.stdout.flush()
    except OSError as e:
        return _stdout_failure(e)
    return None


def _stdout_failure(e: OSError) -> str:
    """Point stdout at /dev/null, so that the interpreter's last flush of what could not be written
    raises nothing more at exit, and say what failed: '' where stdout's reader went away (EPIPE)."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    if e.errno == errno.EPIPE:  # (`prosky ... | head`: nothing more to say to anyone)
        return ""
    return f"cannot write to stdout ({e.strerror or e})"  # a full disk under a redirected stdout


#: torch's words where a tensor's size, the product of counts that each fit in 64 bits, does not.
SIZE_OVERFLOWS = ("Storage size calculation overflowed", "integer multiplication overflow",
                  "Overflow when unpacking long long")


def _memory_failure(e: BaseException) -> str | None:
    """What to say where `e` is a failure to allocate memory, torch's for a tensor (CPU or CUDA) or a
    tensor's size past 64 bits; None for any other error."""
    import torch

    text = str(e)
    if isinstance(e, MemoryError) or isinstance(e, torch.OutOfMemoryError) or "can't allocate memory" in text:
        return _last_line(e)
    if any(w in text for w in SIZE_OVERFLOWS):
        return f"a tensor size past 64 bits: {text.strip().splitlines()[0]}"
    return None


def _last_line(e: BaseException) -> str:
    text = str(e).strip()
    return text.splitlines()[-1] if text else e.__class__.__name__


def _json_default(o):
    if isinstance(o, Path):
        return str(o)
    if hasattr(o, "tolist"):
        return o.tolist()
    raise TypeError(f"not JSON-able: {type(o)}")


if __name__ == "__main__":
    sys.exit(main())
