"""One episode of a block of loaded genomes in its env: eager, or forward + physics fused and compiled."""

from __future__ import annotations

import os
from typing import NamedTuple

import torch

from ..neat.batched_population import PopulationParams, PopulationSpec, population_forward
from ..sim import UavNomaEnv
from . import episode_cache

#: Graphs dynamo may compile for the fused rollout in one process (its default is 8).
RECOMPILE_LIMIT = 256

#: Package loaders a forked process inherited from its parent (`EpisodeRunner.release`).
_INHERITED: list = []

#: Inductor options that older torch versions lack (the FX graph cache's, for the while_loop).
OPTIONAL_OPTIONS = ("unsafe_marked_cacheable_functions",)
#: Inductor options that do not apply to an AOTInductor package (always C++; the FX graph cache's).
NOT_FOR_PACKAGES = ("cpp_wrapper", *OPTIONAL_OPTIONS)


def start_episode(env: UavNomaEnv) -> tuple:
    """(step, carry) of a fresh compiled episode of `env` (LoS always): its pure step and the carried
    tensors [state, alpha, obs, total_r, total_se] that a rollout, or a package of it, starts from."""
    obs, _ = env.reset()
    step, state, alpha = env.functional()
    zeros = torch.zeros(env.num_envs, dtype=env.dtype, device=env.device)
    return step, [state, alpha, obs, zeros, zeros.clone()]


class _Loaded(NamedTuple):
    """A runner's package lookup, kept per spec, layouts and shapes in one process."""

    memo: tuple
    pid: int
    loader: object  # None: no package (torch.compile runs)
    signature: tuple | None  # the inputs it takes (`_signature`)


def _signature(tensors) -> tuple:
    """Shapes, dtypes and contiguity of a package's inputs."""
    return tuple((tuple(t.shape), t.dtype, t.is_contiguous()) for t in tensors)


def supported_options(options: dict) -> dict:
    """`options` less the optional keys the installed inductor lacks (torch.compile rejects an unknown
    one)."""
    from torch._inductor import config as inductor_config  # imported here: torch.compile imports it anyway

    return {k: v for k, v in options.items() if k not in OPTIONAL_OPTIONS or hasattr(inductor_config, k)}


class EpisodeRunner:
    """Runs `env.num_envs // envs_per_genome` genomes, E envs each (genome-major), for one episode.

    `run(params, spec)` takes a loaded population's tensors (`PopulationModule.params()` and `.spec`,
    or a slice of them) and returns (fitness, mean summed SE per step), one per genome. Compiled (LoS
    always only), forward -> argmax -> env physics run as one `torch.compile`d function: the whole
    episode as a `torch.while_loop` of `unroll`-step bodies when `episode_loop`, else `chunk` unrolled
    steps per call. The compiled function is kept while the spec and the env's layouts stay the same.

    With `episode_cache` (a CPU episode loop), an AOTInductor package of the same episode from
    `prosky.train.episode_cache` runs it instead where one exists; where none does, torch.compile runs
    it and a builder process started at exit makes the package for later processes.
    """

    def __init__(self, env: UavNomaEnv, envs_per_genome: int, compile: bool, chunk: int, unroll: int,
                 episode_loop: bool, options: dict, episode_cache: bool = False) -> None:
        self.env, self.e = env, envs_per_genome
        self.compile, self.chunk, self.unroll, self.episode_loop = compile, chunk, unroll, episode_loop
        self.options = options
        # (a package is the whole episode in one call: chunk = num_steps, as the evaluator's CPU loop has it)
        self.episode_cache = bool(episode_cache and compile and episode_loop and env.device.type == "cpu"
                                  and chunk == env.scenario.num_steps)
        self._fused = None
        self._fused_key = None
        self._package: _Loaded | None = None
        self.package_path = None  # the package this runner ran from, if any
        self.last_run = None  # how the last episode ran: "package", "torch.compile" or "eager"

    @torch.no_grad()
    def run(self, params: PopulationParams, spec: PopulationSpec) -> tuple[torch.Tensor, torch.Tensor]:
        """(fitness [G], mean summed SE per step [G]) of the G genomes `params` holds."""
        env, e, T = self.env, self.e, self.env.scenario.num_steps
        if self.compile:
            step, carry = start_episode(env)
            inputs = [*carry, *params]
            package = self._cached_episode(inputs, spec) if self.episode_cache else None
            # the package checks nothing of its inputs: it reads them as the contiguous tensors of the
            # shapes and dtypes it was built for (memo'd with it), or torch.compile runs this episode
            if package is not None and self._package.signature == _signature(inputs):
                carry, self.last_run = package.run(inputs), "package"
                episode_cache.mark_used(self.package_path)
            else:
                fused = self._fused_rollout(step, spec)
                for _ in range(T // self.chunk):
                    carry = fused(*carry, params)
                self.last_run = "torch.compile"
            total_r, total_se = carry[3], carry[4]
        else:
            obs, _ = env.reset()
            total_r = torch.zeros(env.num_envs, dtype=env.dtype, device=env.device)
            total_se = torch.zeros(env.num_envs, dtype=env.dtype, device=env.device)
            for _ in range(T):
                scores = population_forward(obs, params, spec)  # [G, E, n_out]
                obs, r, _, _, info = env.step(scores.argmax(-1).view(-1))
                total_r += r
                total_se += info["se"].sum(-1)
            self.last_run = "eager"
        return (total_r / T).view(-1, e).mean(1), (total_se / T).view(-1, e).mean(1)

    def rollout_fn(self, step, spec: PopulationSpec):
        """The uncompiled `chunk`-step function `_fused_rollout` compiles: (state, alpha, obs, total_r,
        total_se, params) -> the same five after `chunk` steps; `step` is `env.functional()`'s."""
        env = self.env
        n, e, chunk, unroll, episode_loop = env.num_envs // self.e, self.e, self.chunk, self.unroll, \
            self.episode_loop

        def one_step(state, alpha, obs, total_r, total_se, params):
            scores = population_forward(obs, params, spec)  # [N, E, n_out]
            out = step(state, alpha, scores.argmax(-1).view(n * e))
            return out.state, out.alpha, out.obs, total_r + out.reward, total_se + out.se.sum(-1)

        def rollout_chunk(state, alpha, obs, total_r, total_se, params):
            if episode_loop:  # all `chunk` (= num_steps) steps in one while_loop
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

        return rollout_chunk

    def _cached_episode(self, inputs: list, spec: PopulationSpec):
        """The episode's loaded package, or None (then its build is asked for, at exit): looked up
        once per spec, layouts and shapes in each process (a forked worker loads its own). `inputs`:
        the carried tensors, then the genomes' (`PopulationParams`) ones."""
        env = self.env
        params = PopulationParams(*inputs[5:])
        memo = (spec, id(env.users), id(env.clusters), tuple(tuple(t.shape) for t in params))
        if self._package is not None and (self._package.memo, self._package.pid) == (memo, os.getpid()):
            return self._package.loader
        self.release()
        loader, signature = None, None
        folder = episode_cache.cache_dir()
        if folder is not None:
            request = self.build_request(params, spec)
            key = request.key()
            path = folder / f"{key}{episode_cache.SUFFIX}"
            loader = episode_cache.load(path) if path.exists() else None
            if loader is None:
                if not path.exists():  # (a package this process cannot load stays: no build for it)
                    episode_cache.request_build(request, folder, key)
            else:
                self.package_path = path
                # what the builder traced: this env's fresh carried tensors and the contiguous params
                signature = tuple((tuple(t.shape), t.dtype, True) for t in (*inputs[:5], *request.params))
        self._package = _Loaded(memo, os.getpid(), loader, signature)
        return loader

    def release(self) -> None:
        """Let go of the loaded package (its loader's temporary folder goes with it); a forked worker
        does so before it ends, since its exit skips destructors. A loader inherited from the parent
        process is kept instead (in `_INHERITED`): destroying it would remove the parent's folder."""
        if self._package is not None and self._package.pid != os.getpid():
            _INHERITED.append(self._package.loader)
        self._package, self.package_path = None, None

    def build_request(self, params: PopulationParams, spec: PopulationSpec) -> episode_cache.BuildRequest:
        """What a builder needs to make this runner's episode for `params`' shapes into a package."""
        env = self.env
        return episode_cache.BuildRequest(
            env.scenario, env.users.clone(), env.dtype, env.num_envs, self.e, self.chunk, self.unroll, spec,
            tuple(t.clone(memory_format=torch.contiguous_format) for t in params),
            {k: v for k, v in self.options.items() if k not in NOT_FOR_PACKAGES}, torch.get_num_threads())

    def _fused_rollout(self, step, spec: PopulationSpec):
        """The compiled `chunk`-step function for `spec` (rebuilt only when it or the layouts change)."""
        env = self.env
        key = (spec, id(env.users), id(env.clusters))  # new layouts mean new physics constants
        if self._fused is not None and self._fused_key == key:
            return self._fused
        rollout_chunk = self.rollout_fn(step, spec)
        # Every trainer and every capacity growth compiles this same code object anew (the scenario's
        # constants are baked in), so a process that trains several scenarios, like an R_min sweep,
        # passes dynamo's default limit of 8 graphs per code object: allow many more.
        torch._dynamo.config.recompile_limit = max(torch._dynamo.config.recompile_limit, RECOMPILE_LIMIT)
        self._fused = torch.compile(rollout_chunk, fullgraph=True, dynamic=False,
                                    options=supported_options(self.options))
        self._fused_key = key
        return self._fused
