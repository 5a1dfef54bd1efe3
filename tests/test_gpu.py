"""CUDA checks of the env and the population forward (skipped without CUDA)."""

from __future__ import annotations

import pytest
import torch
from _genomes import random_genomes

from prosky.neat import compile_population
from prosky.sim import UavNomaEnv, presets
from prosky.train.neat_trainer import NeatTrainer, neat_config_for

pytestmark = [pytest.mark.gpu,
              pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")]


@pytest.mark.parametrize("preset", ["reference_code", "paper"])
def test_env_on_cuda_equals_cpu(preset):
    scn = presets.get(preset, rmin=0.5)
    acts = torch.randint(0, scn.num_actions, (scn.num_steps, 64), generator=torch.Generator().manual_seed(0))
    envs = [UavNomaEnv(scn, 64, device=d, dtype=torch.float64) for d in ("cpu", "cuda")]
    outs = [env.reset()[0] for env in envs]
    torch.testing.assert_close(outs[1].cpu(), outs[0])
    for t in range(scn.num_steps):
        (o0, r0, *_, i0), (o1, r1, *_, i1) = (env.step(acts[t].to(env.device)) for env in envs)
        torch.testing.assert_close(o1.cpu(), o0)
        torch.testing.assert_close(r1.cpu(), r0)
        torch.testing.assert_close(i1["se"].cpu(), i0["se"])


def test_population_forward_on_cuda_equals_cpu():
    config = neat_config_for(presets.reference_code())
    genomes = random_genomes(config, 50, seed=0)
    net = compile_population(genomes, config)
    obs = torch.randn(50, 3, config.genome.num_inputs) * 20
    torch.testing.assert_close(net.to("cuda")(obs.cuda()).cpu(), net.to("cpu")(obs), rtol=1e-5, atol=1e-4)


def test_trainer_generation_on_cuda_matches_cpu():
    scn = presets.reference_code(num_steps=60)
    config = neat_config_for(scn, pop_size=16)
    fit = [NeatTrainer(scn, config, [0], device=d).evaluator.evaluate(
        NeatTrainer(scn, config, [0]).populations[0].ask())[0].cpu() for d in ("cpu", "cuda")]
    torch.testing.assert_close(fit[1], fit[0], rtol=1e-4, atol=1e-3)
