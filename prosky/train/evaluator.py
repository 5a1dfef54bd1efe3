"""Fitness of a whole population in one batched rollout: population forward + env step per step."""

from __future__ import annotations

import torch

from ..neat.compile_population import PopulationModule, population_forward
from ..neat.population_plan import genome_blocks
from ..sim import UavNomaEnv

#: Depth capacity to start from: NEAT genomes reach 3-4 nodes deep within a few dozen generations, and
#: each capacity growth compiles the fused rollout again (10-15 s here), while passes beyond a genome's
#: depth are cheap (hidden slots only) and leave its outputs unchanged.
MIN_DEPTH = 4

#: Hidden-slot capacity to start from. Published-config runs of 1000 generations often outgrow 8: two of
#: the three seed-0 runs whose compiles were recorded (one per engine, at generations 625 and 792), and
#: each growth compiled again for about 12 s. 16 slots cost about 3-4 ms an episode more than 8 at pop 50
#: (benchmarks/bench_unroll.py --hidden 8 16: min 23.0 against 19.6-19.9 ms).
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

#: Graphs dynamo may compile for the fused rollout in one process (its default is 8).
RECOMPILE_LIMIT = 256

#: Most genomes in one compiled CPU rollout; a larger population runs as consecutive blocks of equal
#: size, at most this many each. Every step reads each genome's padded weights (5 KB at 16 hidden
#: slots), so a rollout of thousands of genomes streams them from memory 300 times an episode, while a
#: block's stay in cache: at pop 5000, 224 us a genome in blocks of 500 or 1000 against 391 in one batch
#: (benchmarks/bench_eval_block.py).
BLOCK = 1000


class PopulationEvaluator:
    """Evaluates N genomes x E envs each in `env` (which holds N * E envs, genome-major).

    One `PopulationModule` is kept and reloaded in place every generation, so its padded capacities
    (and any compiled graph) survive. With `compile=True` (and LoS always) forward -> argmax -> env
    physics run compiled: on CPU the whole episode is one `torch.while_loop` (one call per generation)
    whose body is `unroll` steps (a graph of a few steps compiles several times faster than long
    unrolled chunks), its loop in C++ (`CPU_OPTIONS`); on other devices, or with `episode_loop=False`,
    `chunk` unrolled steps per `torch.compile`d call (no host-side loop condition). Every capacity
    growth compiles again. On this 2-core CPU, with inductor's Python wrapper and 3 steps an
    iteration, the loop's first generation took 16 s with an empty inductor cache and 10 s with a
    warm one, against 27 s and 6 s for 10-step chunks (only graphs without a `while_loop` enter the
    FX graph cache), at about the same episode time; with the C++ loop and 1 step, 12-14 s and 7-8 s
    (benchmarks/bench_first_generation.py).

    Compiled, the genomes run in equal blocks of at most `block` (default: all of them in one, or at
    most `BLOCK` on CPU), one episode per block in an env of block x E envs that shares `env`'s
    generator; the last block is filled up with copies of its last genome, whose results are dropped.
    Blocks need every genome to see the same layouts (the env's users repeat with period E);
    otherwise one block holds all.
    """

    def __init__(self, env: UavNomaEnv, config, n_genomes: int, envs_per_genome: int = 1,
                 compile: bool = False, chunk: int = 10, unroll: int = UNROLL,
                 block: int | None = None, episode_loop: bool | None = None) -> None:
        if env.num_envs != n_genomes * envs_per_genome:
            raise ValueError(f"env: needs {n_genomes} x {envs_per_genome} envs, has {env.num_envs}")
        if block is not None and (not isinstance(block, int) or isinstance(block, bool) or block < 1):
            raise ValueError(f"block: must be an integer >= 1 or None, got {block!r}")
        T = env.scenario.num_steps
        cpu = env.device.type == "cpu"
        self.episode_loop = cpu if episode_loop is None else bool(episode_loop)
        if self.episode_loop:
            chunk = T
        self.chunk = next(c for c in range(min(chunk, T), 0, -1) if T % c == 0)  # divides num_steps
        if not isinstance(unroll, int) or unroll < 1:
            raise ValueError(f"unroll: must be an integer >= 1, got {unroll!r}")
        self.unroll = next(c for c in range(min(unroll, self.chunk), 0, -1) if self.chunk % c == 0)
        self.env, self.config = env, config
        self.n, self.e = n_genomes, envs_per_genome
        self.compile = compile and env.scenario.los_model == "always"
        self.options = dict(INDUCTOR_OPTIONS, **(CPU_OPTIONS if cpu else {}))  # of the fused rollout
        self.net: PopulationModule | None = None
        self._fused = None
        self._fused_spec = None
        self.max_block = (BLOCK if cpu else n_genomes) if block is None else block
        self._plan_blocks()

    def _plan_blocks(self) -> None:
        """`block` and `block_env` for the env's current layouts."""
        env, n, e = self.env, self.n, self.e
        users = env.users.view(n, e, *env.users.shape[1:])
        same = bool((users == users[:1]).all())  # genome g's E envs see genome 0's layouts, every g
        blocks = -(-n // self.max_block) if self.compile and same else 1
        self.block = -(-n // blocks)  # equal blocks: the last one is filled up with fewer copies
        self._users = env.users
        self.block_env = env
        if self.block < n:
            self.block_env = UavNomaEnv(env.scenario, num_envs=self.block * e, device=env.device,
                                        dtype=env.dtype, users=env.users[: self.block * e],
                                        validate_actions=env.validate_actions)
            self.block_env.generator = env.generator  # one random stream, checkpointed with the env

    def _load(self, genomes: list) -> PopulationModule:
        if self.net is None:
            self.net = PopulationModule(genomes, self.config, dtype=self.env.dtype, device=self.env.device,
                                        min_depth=MIN_DEPTH, min_hidden=MIN_HIDDEN)
        else:
            self.net.load(genomes)
        return self.net

    @torch.no_grad()
    def evaluate(self, genomes: list) -> tuple[torch.Tensor, torch.Tensor]:
        """(fitness [N], mean summed SE per step [N]) of `genomes`: one episode each, averaged over E."""
        if len(genomes) != self.n:
            raise ValueError(f"genomes: expected {self.n}, got {len(genomes)}")
        if self.env.users is not self._users:  # set_users since: the blocks follow the new layouts
            self._plan_blocks()
        if self.block == self.n:
            return self._evaluate_block(genomes)
        parts = [self._evaluate_block(g) for g in genome_blocks(genomes, self.block)]
        fitness, se = (torch.cat([p[i] for p in parts])[: self.n] for i in range(2))
        return fitness, se

    def _evaluate_block(self, genomes) -> tuple[torch.Tensor, torch.Tensor]:
        """One episode of `block` genomes in `block_env`."""
        env, e, T = self.block_env, self.e, self.env.scenario.num_steps
        net = self._load(genomes)
        obs, _ = env.reset()
        total_r = torch.zeros(env.num_envs, dtype=env.dtype, device=env.device)
        total_se = torch.zeros(env.num_envs, dtype=env.dtype, device=env.device)
        if self.compile:
            step, state, alpha = env.functional()
            fused = self._fused_rollout(step, net)
            params = net.params()
            for _ in range(T // self.chunk):
                state, alpha, obs, total_r, total_se = fused(state, alpha, obs, total_r, total_se, params)
        else:
            params, spec = net.params(), net.spec
            for _ in range(T):
                scores = population_forward(obs, params, spec)  # [N, E, n_out]
                obs, r, _, _, info = env.step(scores.argmax(-1).view(-1))
                total_r += r
                total_se += info["se"].sum(-1)
        return (total_r / T).view(-1, e).mean(1), (total_se / T).view(-1, e).mean(1)

    def _fused_rollout(self, step, net: PopulationModule):
        """The compiled `chunk`-step function for the net's current spec (rebuilt only when it changes)."""
        spec = net.spec
        env = self.block_env
        key = (spec, id(env.users), id(env.clusters))  # new layouts mean new physics constants
        if self._fused is not None and self._fused_spec == key:
            return self._fused
        n, e, chunk, unroll = self.block, self.e, self.chunk, self.unroll

        def one_step(state, alpha, obs, total_r, total_se, params):
            scores = population_forward(obs, params, spec)  # [N, E, n_out]
            out = step(state, alpha, scores.argmax(-1).view(n * e))
            return out.state, out.alpha, out.obs, total_r + out.reward, total_se + out.se.sum(-1)

        def rollout_chunk(state, alpha, obs, total_r, total_se, params):
            if self.episode_loop:  # all `chunk` (= num_steps) steps in one while_loop
                def body(i, *carry):
                    for _ in range(unroll):
                        carry = one_step(*carry, params)
                    return (i + 1, *carry)

                i0 = torch.zeros((), dtype=torch.int64, device=state.device)
                return torch.while_loop(lambda i, *carry: i < chunk // unroll, body,
                                        (i0, state, alpha, obs, total_r, total_se))[1:]
            for _ in range(chunk):
                state, alpha, obs, total_r, total_se = one_step(state, alpha, obs, total_r, total_se, params)
            return state, alpha, obs, total_r, total_se

        # Every trainer and every capacity growth compiles this same code object anew (the scenario's
        # constants are baked in), so a process that trains several scenarios, like an R_min sweep,
        # passes dynamo's default limit of 8 graphs per code object: allow many more.
        torch._dynamo.config.recompile_limit = max(torch._dynamo.config.recompile_limit, RECOMPILE_LIMIT)
        self._fused = torch.compile(rollout_chunk, fullgraph=True, dynamic=False, options=self.options)
        self._fused_spec = key
        return self._fused
