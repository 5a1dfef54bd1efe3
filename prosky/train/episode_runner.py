"""One episode of a block of loaded genomes in its env: eager, or forward + physics fused and compiled."""

from __future__ import annotations

import torch

from ..neat.batched_population import PopulationParams, PopulationSpec, population_forward
from ..sim import UavNomaEnv

#: Graphs dynamo may compile for the fused rollout in one process (its default is 8).
RECOMPILE_LIMIT = 256


class EpisodeRunner:
    """Runs `env.num_envs // envs_per_genome` genomes, E envs each (genome-major), for one episode.

    `run(params, spec)` takes a loaded population's tensors (`PopulationModule.params()` and `.spec`,
    or a slice of them) and returns (fitness, mean summed SE per step), one per genome. Compiled (LoS
    always only), forward -> argmax -> env physics run as one `torch.compile`d function: the whole
    episode as a `torch.while_loop` of `unroll`-step bodies when `episode_loop`, else `chunk` unrolled
    steps per call. The compiled function is kept while the spec and the env's layouts stay the same.
    """

    def __init__(self, env: UavNomaEnv, envs_per_genome: int, compile: bool, chunk: int, unroll: int,
                 episode_loop: bool, options: dict) -> None:
        self.env, self.e = env, envs_per_genome
        self.compile, self.chunk, self.unroll, self.episode_loop = compile, chunk, unroll, episode_loop
        self.options = options
        self._fused = None
        self._fused_key = None

    @torch.no_grad()
    def run(self, params: PopulationParams, spec: PopulationSpec) -> tuple[torch.Tensor, torch.Tensor]:
        """(fitness [G], mean summed SE per step [G]) of the G genomes `params` holds."""
        env, e, T = self.env, self.e, self.env.scenario.num_steps
        obs, _ = env.reset()
        total_r = torch.zeros(env.num_envs, dtype=env.dtype, device=env.device)
        total_se = torch.zeros(env.num_envs, dtype=env.dtype, device=env.device)
        if self.compile:
            step, state, alpha = env.functional()
            fused = self._fused_rollout(step, spec)
            for _ in range(T // self.chunk):
                state, alpha, obs, total_r, total_se = fused(state, alpha, obs, total_r, total_se, params)
        else:
            for _ in range(T):
                scores = population_forward(obs, params, spec)  # [G, E, n_out]
                obs, r, _, _, info = env.step(scores.argmax(-1).view(-1))
                total_r += r
                total_se += info["se"].sum(-1)
        return (total_r / T).view(-1, e).mean(1), (total_se / T).view(-1, e).mean(1)

    def _fused_rollout(self, step, spec: PopulationSpec):
        """The compiled `chunk`-step function for `spec` (rebuilt only when it or the layouts change)."""
        env = self.env
        key = (spec, id(env.users), id(env.clusters))  # new layouts mean new physics constants
        if self._fused is not None and self._fused_key == key:
            return self._fused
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

        # Every trainer and every capacity growth compiles this same code object anew (the scenario's
        # constants are baked in), so a process that trains several scenarios, like an R_min sweep,
        # passes dynamo's default limit of 8 graphs per code object: allow many more.
        torch._dynamo.config.recompile_limit = max(torch._dynamo.config.recompile_limit, RECOMPILE_LIMIT)
        self._fused = torch.compile(rollout_chunk, fullgraph=True, dynamic=False, options=self.options)
        self._fused_key = key
        return self._fused
