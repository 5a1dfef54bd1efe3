"""Fitness of a whole population in one batched rollout: population forward + env step per step."""

from __future__ import annotations

import warnings

import torch

from ..errors import check_count
from ..neat.batched_population import PopulationModule, PopulationParams
from ..sim import UavNomaEnv
from .episode_runner import EpisodeRunner
from .worker import EpisodeWorker, can_fork, usable_cpus

#: Depth capacity to start from: NEAT genomes reach 3-4 nodes deep within a few dozen generations, and
#: each capacity growth compiles the fused rollout again (10-15 s here), while passes beyond a genome's
#: depth are cheap (hidden slots only) and leave its outputs unchanged.
MIN_DEPTH = 4

#: Hidden-slot capacity to start from. Published-config runs of 1000 generations often outgrow 8: two of
#: the three seed-0 runs whose compiles were recorded (one per engine, at generations 625 and 792), and
#: each growth compiled again for about 12 s. 16 slots cost about 2 ms an episode more than 8 at pop 50
#: (benchmarks/bench_unroll.py --hidden 8 16: min 10.0 against 7.9 ms at 4b1cc28; 23.0 against 19.6-19.9
#: in an older round).
MIN_HIDDEN = 16

#: Steps per iteration of the CPU episode loop (a divisor of num_steps is used). With inductor's Python
#: wrapper 3 steps an iteration paid off (each iteration allocated its buffers from Python: 20 against 25
#: ms an episode, benchmarks/bench_unroll.py); with the C++ loop (`CPU_OPTIONS`) 1 step compiles 3-4 s
#: faster for an episode under 1 ms slower at pop 50 (benchmarks/bench_first_generation.py --modes
#: loop:1 loop:3: first generation 14.0 against 17.6-19.8 s cold, 7.7 against 10.3 s warm; episodes
#: 12.6-13.1 against 12.1-12.2 ms).
UNROLL = 1

#: Inductor options of the fused rollout: no size, alignment and scalar asserts on its tensors. The
#: generated wrapper checks every input of the loop body on every iteration (about 2 us each), and the
#: inputs are the rollout's own fixed buffers (dynamo's guards check the outer call's arguments).
INDUCTOR_OPTIONS = {"size_asserts": False, "alignment_asserts": False, "scalar_asserts": False}

#: Added on CPU (benchmarks/bench_first_generation.py --modes loop:3 loop:3:-KEY measures each; pop 50,
#: 3 steps an iteration, episodes in ms, medians of 2 fresh processes cold and 2 warm):
#: - cpp_wrapper: the episode loop in C++ instead of generated Python, which allocates every buffer of
#:   the loop body from Python each iteration: 13.5-13.9 against 15.7-15.8, for a compile about 1 s
#:   longer cold and the same warm;
#: - realize_reads_threshold 1 (inductor's default is 4): a value read more than once is computed once
#:   into a buffer, not inlined into each reader (the observation was recomputed, gathers included,
#:   inside the input layer's reduction loop): 11.9-12.2 against 13.5-13.9;
#: - cpp.enable_loop_tail_vec off: the tails of loops shorter than a vector (the 11 inputs, the users,
#:   the shares) run as scalar code instead of masked vector code, which AVX2 emulates element by element:
#:   (1 step an iteration) 10.7-11.3 against 11.5-11.8 ms, the same compile times.
CPU_OPTIONS = {"cpp_wrapper": True, "realize_reads_threshold": 1, "cpp.enable_loop_tail_vec": False}

#: Added where the episode is a `torch.while_loop`: inductor's FX graph cache (and AOTAutograd's) may
#: store the compiled episode. By default they skip every graph that holds a higher-order operator, so
#: each new process traced, lowered and generated the episode's code again (only its C++ build was
#: cached on disk). The cache key hashes the loop's condition and body graphs (a scenario with another
#: R_min, whose constants live only in the body, misses: tests/test_train_neat.py), and this marks
#: `while_loop` itself cacheable for the installed torch version only, as the option's contract asks.
#: benchmarks/bench_first_generation.py --modes loop:1 loop:1:-unsafe_marked_cacheable_functions
#: measures the first generation with and without it.
LOOP_OPTIONS = {"unsafe_marked_cacheable_functions": {"torch.ops.higher_order.while_loop": torch.__version__}}


#: Most genomes in one compiled CPU rollout; a larger population runs as consecutive blocks of equal
#: size, at most this many each. Every step reads each genome's padded weights (5 KB at 16 hidden
#: slots), so a rollout of thousands of genomes streams them from memory 300 times an episode, while a
#: block's stay in cache: at pop 5000, 224 us a genome in blocks of 500 or 1000 against 391 in one batch
#: (benchmarks/bench_eval_block.py). With 2 processes sharing the 16 MB L3, blocks of 250 beat 1000
#: (834 at pop 5000) in every paired run: `bench_eval_block.py --processes 2`, min / median ms, 630 / 699
#: against 796 / 993 and 748 / 821 against 811 / 1146 at 5,000, 315 / 328 against 422 / 532 at 2,000;
#: a tie with blocks of 500 at 1,000 (169 / 172 against 161 / 173); 125 lost (859 / 901 at 5,000). In
#: the trainer (`bench_scale.py --settings 5000 --block 250|1000`, alternating) the episodes took
#: 623-644 ms a generation against 710-1036.
BLOCK = 250


#: Fewest genomes for which a compiled CPU evaluation uses 2 processes by default. On this 2-core
#: CPU (benchmarks/bench_processes.py, the published experiment, evaluation time of 2 processes over
#: 1): 0.70 at 100 and 200 genomes and 0.64-0.70 at 500, in every run; at 50 from 0.87 to 1.20 across
#: runs of the same command in one hour (the whole 1000-generation run: 16.6 against 18.5 s in one
#: run, 17.0 against 16.3 s in another), so a population of 50 stays in 1 process.
MIN_GENOMES_FOR_WORKERS = 100


def default_processes(env: UavNomaEnv, compile: bool, n_genomes: int) -> int:
    """Processes a compiled CPU evaluation of `n_genomes` uses by default: 2 from
    `MIN_GENOMES_FOR_WORKERS` genomes where there are 2 cores to run them on and a worker can be forked
    (one torch thread each), else 1."""
    usable = compile and env.device.type == "cpu" and env.scenario.los_model == "always" and can_fork()
    many = n_genomes >= MIN_GENOMES_FOR_WORKERS
    return 2 if usable and many and usable_cpus() >= 2 and torch.get_num_threads() == 1 else 1


class PopulationEvaluator:
    """Evaluates N genomes x E envs each in `env` (which holds N * E envs, genome-major).

    One `PopulationModule` is kept and reloaded in place every generation, so its padded capacities
    (and any compiled graph) survive. With `compile=True` (and LoS always) forward -> argmax -> env
    physics run compiled (`EpisodeRunner`): on CPU the whole episode is one `torch.while_loop` (one
    call per generation) whose body is `unroll` steps (a graph of a few steps compiles several times
    faster than long unrolled chunks), its loop in C++ (`CPU_OPTIONS`); on other devices, or with
    `episode_loop=False`, `chunk` unrolled steps per `torch.compile`d call (no host-side loop
    condition). Every capacity growth compiles again. On this 2-core CPU, with inductor's Python
    wrapper and 3 steps an iteration, the loop's first generation took 16 s with an empty inductor
    cache and 10 s with a warm one, against 27 s and 6 s for 10-step chunks (then only graphs without
    a `while_loop` entered the FX graph cache), at about the same episode time; with the C++ loop and 1
    step, 12-14 s and 7-8 s, and with the loop in the FX graph cache too (`LOOP_OPTIONS`) 16.5-19.0 s
    and 5.2-6.1 s, on a slower day where the loop without it took 9.0-9.6 s warm
    (benchmarks/bench_first_generation.py).

    Compiled, the genomes run in equal blocks of at most `block` (default: all of them in one, or at
    most `BLOCK` on CPU), one episode per block in an env of block x E envs that shares `env`'s
    generator; the last block is filled up with copies of its last genome, whose results are dropped.
    Blocks need every genome to see the same layouts (the env's users repeat with period E);
    otherwise one block holds all.

    `processes` > 1 (CPU, compiled, LoS always) splits the blocks round-robin between this process
    and up to `processes - 1` forked `EpisodeWorker`s (no more workers than blocks to give them):
    this process loads every block's parameters, sends the workers theirs, runs its own, then
    collects. The default (`default_processes`) is 2 from `MIN_GENOMES_FOR_WORKERS` genomes on a CPU
    with 2 usable cores and 1 torch thread.
    `episode_cache` (on by default; `PROSKY_EPISODE_CACHE=0` turns it off everywhere): a compiled CPU
    episode runs from an AOTInductor package of it where `prosky.train.episode_cache` holds one, which
    spares a process dynamo, inductor and the compile; where none is held, torch.compile runs it and a
    builder process started when this one exits writes the package for the next process.
    No number changes: each genome's episode is computed apart from the others' (bit for bit the same
    in the tests, across block sizes and processes). Workers start at the first evaluation, and again
    after `set_users`; `len(workers)` is how many run (none where blocks are not used: genomes that
    see different layouts, or eager evaluation).
    """

    def __init__(self, env: UavNomaEnv, config, n_genomes: int, envs_per_genome: int = 1,
                 compile: bool = False, chunk: int = 10, unroll: int = UNROLL,
                 block: int | None = None, episode_loop: bool | None = None,
                 processes: int | None = None, episode_cache: bool = True) -> None:
        if env.num_envs != n_genomes * envs_per_genome:
            raise ValueError(f"env: needs {n_genomes} x {envs_per_genome} envs, has {env.num_envs}")
        check_count("block", block, or_none=True)
        check_count("chunk", chunk)
        check_count("unroll", unroll)
        T = env.scenario.num_steps
        cpu = env.device.type == "cpu"
        self.episode_loop = cpu if episode_loop is None else bool(episode_loop)
        if self.episode_loop:
            chunk = T
        self.chunk = next(c for c in range(min(chunk, T), 0, -1) if T % c == 0)  # divides num_steps
        self.unroll = next(c for c in range(min(unroll, self.chunk), 0, -1) if self.chunk % c == 0)
        self.env, self.config = env, config
        self.n, self.e = n_genomes, envs_per_genome
        self.compile = compile and env.scenario.los_model == "always"
        if compile and not self.compile:
            warnings.warn(f"compile=True: the fused episode needs los_model 'always' (this scenario's "
                          f"{env.scenario.los_model!r} draws LoS at random every step); evaluating eagerly",
                          stacklevel=2)
        if processes is None:
            processes = default_processes(env, self.compile, n_genomes)
        check_count("processes", processes, or_none=True)
        if processes > 1 and not (self.compile and cpu and can_fork()):
            raise ValueError("processes: more than 1 needs compile=True, a CPU env with los_model 'always' "
                             "and a platform that can fork (Linux, outside a daemonic process)")
        self.processes = processes
        self.episode_cache = bool(episode_cache)
        # of the fused rollout (inductor's lacking keys are dropped when it compiles: not imported here)
        self.options = dict(INDUCTOR_OPTIONS, **(CPU_OPTIONS if cpu else {}),
                            **(LOOP_OPTIONS if self.episode_loop and self.compile else {}))
        self.net: PopulationModule | None = None
        self.workers: list[EpisodeWorker] = []
        self.max_block = (BLOCK if cpu else n_genomes) if block is None else block
        self._plan_blocks()

    def _plan_blocks(self) -> None:
        """`block`, `block_env` and `runner` for the env's current layouts (workers start anew)."""
        env, n, e = self.env, self.n, self.e
        users = env.users.view(n, e, *env.users.shape[1:])
        same = bool((users == users[:1]).all())  # genome g's E envs see genome 0's layouts, every g
        blocks = -(-n // self.max_block) if self.compile and same else 1
        k = min(self.processes, n) if self.compile and same else 1
        blocks = k * -(-blocks // k)  # about as many for each process
        self.block = -(-n // blocks)  # equal blocks: the last one is filled up with fewer copies
        k = min(k, -(-n // self.block))  # a process for each block at most
        self._users = env.users
        self.block_env = env
        if self.block < n:
            self.block_env = UavNomaEnv(env.scenario, num_envs=self.block * e, device=env.device,
                                        dtype=env.dtype, users=env.users[: self.block * e],
                                        validate_actions=env.validate_actions)
            self.block_env.generator = env.generator  # one random stream, checkpointed with the env
        self.runner = EpisodeRunner(self.block_env, e, self.compile, self.chunk, self.unroll,
                                    self.episode_loop, self.options, self.episode_cache)
        self.close()
        self._worker_count = k - 1

    def close(self) -> None:
        """Stop the worker processes (they start again at the next evaluation)."""
        for w in self.workers:
            w.close()
        self.workers = []

    def _load(self, genomes, population: int | None = None) -> PopulationModule:
        """The genomes in the padded tensors (``population`` rows: the last genome fills the rest)."""
        if self.net is None:
            self.net = PopulationModule(genomes, self.config, dtype=self.env.dtype, device=self.env.device,
                                        min_depth=MIN_DEPTH, min_hidden=MIN_HIDDEN, population=population)
        else:
            self.net.load(genomes, population)
        return self.net

    @torch.no_grad()
    def evaluate(self, genomes) -> tuple[torch.Tensor, torch.Tensor]:
        """(fitness [N], mean summed SE per step [N]) of `genomes`: one episode each, averaged over E."""
        if len(genomes) != self.n:
            raise ValueError(f"genomes: expected {self.n}, got {len(genomes)}")
        if self.env.users is not self._users:  # set_users since: the blocks follow the new layouts
            self._plan_blocks()
        if self.block == self.n:
            net = self._load(genomes)
            return self.runner.run(net.params(), net.spec)
        net = self._load(genomes, -(-self.n // self.block) * self.block)  # every block at once
        params, spec, b = net.params(), net.spec, self.block
        count, k = net.capacities["population"] // b, 1 + self._worker_count

        def block(i: int) -> PopulationParams:  # block i's genomes: contiguous views
            return PopulationParams(*(t[i * b : (i + 1) * b] for t in params))

        if not self.workers:
            self.workers = [EpisodeWorker(self.runner) for _ in range(self._worker_count)]
        try:
            for w, worker in enumerate(self.workers, start=1):  # theirs first, so that they start early
                worker.submit([(tuple(t.numpy() for t in block(i)), spec) for i in range(w, count, k)])
            parts: list = [None] * count
            for i in range(0, count, k):
                parts[i] = self.runner.run(block(i), spec)
            for w, worker in enumerate(self.workers, start=1):
                for i, part in zip(range(w, count, k), worker.collect(), strict=True):
                    parts[i] = part
        except BaseException:  # a worker failed, or this process was interrupted: start afresh next time
            self.close()
            raise
        fitness, se = (torch.cat([p[i] for p in parts])[: self.n] for i in range(2))
        return fitness, se
