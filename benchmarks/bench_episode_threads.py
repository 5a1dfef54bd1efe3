"""One compiled episode of 50 genomes against two of 25 in two threads of one process, side by side.

    python benchmarks/bench_episode_threads.py [--generations 30] [--rounds 3] [--repeats 30] [--busy]

The compiled CPU episode (`EpisodeRunner.run`: one `torch.while_loop` in C++) runs without Python's GIL,
so two threads of one process can run two episodes at once, without the pickling and pipes of the
forked workers (`PopulationEvaluator(processes=2)`). The genomes: the published experiment's
(presets.reference_code(), the trainer's default config, pop 50, seed 0) after --generations
generations of `NeatTrainer(compile=True)`. Timed, --repeats calls each, in alternating order for
--rounds rounds (min / median ms): the 50 genomes in one episode; genomes 0-24 alone; and genomes 0-24
in this thread while 25-49 run in a second one, each half in its own `PopulationEvaluator` (its own env
and compiled episode). The halves' fitnesses must equal the whole episode's, bit for bit (asserted).
--busy keeps a pure-Python loop running in another process throughout, as a second core busy with
other work would.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import statistics
import threading
import time

import torch

from prosky.sim import UavNomaEnv, presets
from prosky.train.evaluator import PopulationEvaluator
from prosky.train.neat_trainer import NeatTrainer, neat_config_for

# This measures torch.compile's episode in threads:
# no episode packages (prosky.train.episode_cache), nor builder processes beside it, here or in the
# processes it starts.
os.environ["PROSKY_EPISODE_CACHE"] = "0"


def _spin() -> None:
    while True:
        pass


def _timed(f, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        out.append(1e3 * (time.perf_counter() - t))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, default=30)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--busy", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(1)
    scn = presets.reference_code()
    cfg = neat_config_for(scn)
    trainer = NeatTrainer(scn, cfg, [0], compile=True, processes=1)
    for _ in range(args.generations):
        trainer.step()
    rows = trainer.populations[0].ask()
    genomes = [rows[i] for i in range(len(rows))]
    n, h = len(genomes), len(genomes) // 2

    def evaluator(k: int) -> PopulationEvaluator:
        return PopulationEvaluator(UavNomaEnv(scn, num_envs=k, seed=0), cfg, k, compile=True, processes=1)

    whole, first, second = evaluator(n), evaluator(h), evaluator(n - h)
    f_whole, _ = whole.evaluate(genomes)
    f_halves = torch.cat([first.evaluate(genomes[:h])[0], second.evaluate(genomes[h:])[0]])
    assert torch.equal(f_whole, f_halves), "the halves' fitnesses differ from the whole episode's"
    loaded = [(e.runner, e._load(part)) for e, part in ((whole, genomes), (first, genomes[:h]),
                                                        (second, genomes[h:]))]
    (r_w, net_w), (r_a, net_a), (r_b, net_b) = loaded

    def one() -> None:
        r_w.run(net_w.params(), net_w.spec)

    def half() -> None:
        r_a.run(net_a.params(), net_a.spec)

    def two_threads() -> None:
        other = threading.Thread(target=lambda: r_b.run(net_b.params(), net_b.spec))
        other.start()
        half()
        other.join()

    spinner = None
    if args.busy:
        spinner = multiprocessing.get_context("fork").Process(target=_spin, daemon=True)
        spinner.start()
    try:
        cases = {"one episode of 50": one, "one of 25": half, "two threads of 25": two_threads}
        times: dict[str, list[float]] = {k: [] for k in cases}
        for r in range(args.rounds):
            order = list(cases) if r % 2 == 0 else list(reversed(cases))
            for k in order:
                times[k] += _timed(cases[k], args.repeats)
    finally:
        if spinner is not None:
            spinner.terminate()
    load = "another core busy" if args.busy else "no other load"
    print(f"episodes of generation {args.generations}'s genomes, {load}; min / median ms of {args.rounds} x "
          f"{args.repeats} calls")
    for k, ts in times.items():
        print(f"- {k}: {min(ts):.2f} / {statistics.median(ts):.2f}")
    ratio = statistics.median(times["two threads of 25"]) / statistics.median(times["one episode of 50"])
    print(f"two threads / one episode (medians): {ratio:.2f}")


if __name__ == "__main__":
    main()
