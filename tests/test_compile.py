"""Compiled genomes and populations against the plain-Python reference ``activate`` (float64, 1e-6)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from _genomes import edge_case_genome, make_config, random_genomes

from prosky.neat.activations import ACTIVATIONS, AGGREGATIONS
from prosky.neat.batched_population import PopulationModule, plan_genome, population_forward
from prosky.neat.compile import (
    ACTIVATION_NAMES,
    AGGREGATION_NAMES,
    compile_genome,
    compile_population,
    required_graph,
)
from prosky.neat.config import Config
from prosky.neat.feedforward import activate
from prosky.neat.genes import ConnectionGene, NodeGene
from prosky.neat.genome import Genome

REPO = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit.*is deprecated:DeprecationWarning")
PUBLISHED = REPO / "prosky" / "data" / "prosky-published.ini"
F64 = torch.float64




def reference(genome: Genome, config: Config, x: torch.Tensor) -> torch.Tensor | None:
    """activate() row by row [B, n_out]; None when the reference overflows or gives NaN."""
    try:
        out = torch.tensor([activate(genome, config, row.tolist()) for row in x], dtype=F64)
    except (OverflowError, ValueError):
        return None
    return None if out.isnan().any() or out.isinf().any() else out


def close(a: torch.Tensor, b: torch.Tensor) -> None:
    """Agreement to 1e-6 (relative for large values)."""
    torch.testing.assert_close(a, b, atol=1e-6, rtol=1e-6)


def test_registries_match_neat_python_names():
    assert set(ACTIVATION_NAMES) == set(ACTIVATIONS) and set(AGGREGATION_NAMES) == set(AGGREGATIONS)


def test_every_activation_and_aggregation_matches_reference():
    config = make_config(n_in=4, n_out=len(AGGREGATION_NAMES))
    ramp = torch.linspace(-2, 2, 41, dtype=F64)[:, None] * torch.tensor([1.0, -0.5, 0.3, 0.7], dtype=F64)
    x = torch.cat([ramp, torch.zeros(1, 4, dtype=F64)])  # [42, n_in], kinks and zeros included
    for act in ACTIVATION_NAMES:
        g, inn = Genome(0), iter(range(1, 100))
        for o, agg in enumerate(AGGREGATION_NAMES):
            h = 100 + o
            g.nodes[o] = NodeGene(o, 0.2, 0.9, act, agg)
            g.nodes[h] = NodeGene(h, -0.1, 1.1, act, agg)
            for i, w in zip((-1, -2, -3), (0.8, -0.6, 1.3), strict=True):
                g.connections[(i, h)] = ConnectionGene((i, h), w, True, next(inn))
                g.connections[(i, o)] = ConnectionGene((i, o), -w / 2, True, next(inn))
            g.connections[(h, o)] = ConnectionGene((h, o), 0.7, True, next(inn))
        ref = reference(g, config, x)
        assert ref is not None, act
        close(compile_genome(g, config, dtype=F64)(x), ref)
        pop = compile_population([g, g], config, dtype=F64)
        close(pop(x[None].expand(2, -1, -1))[0], ref)


def test_edge_cases_prune_and_match():
    config = make_config()
    g = edge_case_genome()
    assert set(required_graph(g, config)) == {-1, -4, 0, 1, 2, 10, 11}  # -2, -3, 12, 13, 14 drop out
    x = torch.randn(16, 4, dtype=F64)
    for agg in AGGREGATION_NAMES:
        g = edge_case_genome("tanh", agg)
        close(compile_genome(g, config, dtype=F64)(x), reference(g, config, x))


@pytest.mark.parametrize("options", [(ACTIVATION_NAMES, AGGREGATION_NAMES), (ACTIVATION_NAMES, ("sum",)),
                                     (("identity", "relu"), ("sum",))])
def test_random_genomes_match_reference(options):
    config = make_config(*options)
    genomes = random_genomes(config, 60, seed=len(options[0]) + len(options[1]))
    genomes.append(edge_case_genome(options[0][-1], options[1][0]))
    x = torch.rand(8, 4, dtype=F64) * 2 - 1  # [B, n_in]
    pop = compile_population(genomes, config, dtype=F64)
    out = pop(x.expand(len(genomes), -1, -1))  # [P, B, n_out]
    checked = 0
    for i, g in enumerate(genomes):
        ref = reference(g, config, x)
        if ref is None:
            continue
        checked += 1
        close(compile_genome(g, config, dtype=F64)(x), ref)
        close(out[i], ref)
    assert checked >= 50
    assert any(len(g.nodes) > 3 for g in genomes) and any(not c.enabled for g in genomes
                                                          for c in g.connections.values())


def test_population_equals_per_genome_modules_and_input_forms():
    config = make_config()
    genomes = random_genomes(config, 20, seed=3)
    pop = compile_population(genomes, config, dtype=F64)
    obs = torch.rand(20, 3, 4, dtype=F64)  # [P, E, n_in]
    out = pop(obs)
    assert out.shape == (20, 3, 3)
    torch.testing.assert_close(pop(obs.reshape(60, 4)), out, rtol=0, atol=0)  # [P * E, n_in] form
    for i, g in enumerate(genomes):
        torch.testing.assert_close(out[i], compile_genome(g, config, dtype=F64)(obs[i]), equal_nan=True)


def test_dtype_follows_to():
    config = make_config(("identity", "relu"), ("sum",))
    genomes = random_genomes(config, 5, seed=4)
    pop = compile_population(genomes, config).to(F64)
    assert pop(torch.rand(5, 1, 4, dtype=F64)).dtype == F64
    net = compile_genome(genomes[0], config).to(F64)
    assert net(torch.rand(2, 4, dtype=F64)).dtype == F64


@pytest.mark.parametrize("options", [(("identity", "relu"), ("sum",)), (ACTIVATION_NAMES, AGGREGATION_NAMES)])
def test_capacity_growth_and_in_place_reload(options):
    config = make_config(*options)
    small = random_genomes(config, 6, seed=5, max_mutations=0)
    pop = PopulationModule(small, config, min_hidden=1, min_fan_in=1, min_depth=1, dtype=F64)
    caps = pop.capacities
    fan_in = 0 if options[1] == ("sum",) else 1  # the sum path keeps no fan-in slots; else min_fan_in
    assert caps == {"population": 6, "nodes": 3 + 1, "hidden": 1, "fan_in": fan_in, "depth": 1}
    params = pop.params()
    small2 = random_genomes(config, 6, seed=6, max_mutations=0)
    assert pop.load(small2) is False and pop.params().bias is params.bias  # same tensors, new values
    x = torch.rand(6, 2, 4, dtype=F64)
    for i, g in enumerate(small2):
        close(pop(x)[i], reference(g, config, x[i]))
    big = random_genomes(config, 6, seed=7, max_mutations=25)
    assert pop.load(big) is True
    grown = pop.capacities
    plans = [plan_genome(g, config.genome.input_keys, config.genome.output_keys) for g in big]
    assert grown["hidden"] >= max(len(p.hidden) for p in plans) > 1
    assert grown["depth"] >= max(p.depth for p in plans) > 1
    out = pop(x)
    for i, g in enumerate(big):
        ref = reference(g, config, x[i])
        if ref is not None:
            close(out[i], ref)
    assert pop.load(small) is False and pop.capacities == grown  # capacities never shrink
    for i, g in enumerate(small):
        close(pop(x)[i], reference(g, config, x[i]))


def test_torch_compile_fullgraph_without_recompiles():
    config = make_config(("identity", "relu"), ("sum",), n_in=11, n_out=32)
    pop = compile_population(random_genomes(config, 10, seed=8), config)
    fn = torch.compile(population_forward, fullgraph=True, dynamic=False)
    obs = torch.rand(10, 2, 11)
    spec = pop.spec
    torch.testing.assert_close(fn(obs, pop.params(), spec), pop(obs))
    genomes = random_genomes(config, 10, seed=9, max_mutations=2)
    assert pop.load(genomes) is False
    with torch._dynamo.config.patch(error_on_recompile=True):
        torch.testing.assert_close(fn(obs, pop.params(), spec), pop(obs))
    ref = torch.stack([compile_genome(g, config)(obs[i]) for i, g in enumerate(genomes)])
    torch.testing.assert_close(fn(obs, pop.params(), spec), ref, rtol=1e-5, atol=1e-5)


def test_general_path_compiles_fullgraph():
    config = make_config()
    pop = compile_population(random_genomes(config, 6, seed=10), config, dtype=F64)
    obs = torch.rand(6, 2, 4, dtype=F64)
    fn = torch.compile(population_forward, fullgraph=True, dynamic=False, backend="aot_eager")
    torch.testing.assert_close(fn(obs, pop.params(), pop.spec), pop(obs), equal_nan=True)


def test_cycle_is_rejected():
    config = make_config()
    g = edge_case_genome()
    g.connections[(1, 11)] = ConnectionGene((1, 11), 1.0, True, 99)  # 11 -> 10 -> 1 -> 11
    with pytest.raises(ValueError, match="cycle"):
        compile_genome(g, config)
    with pytest.raises(ValueError, match="cycle"):
        compile_population([g], config)


@pytest.mark.parametrize("mode", ["script", "trace"])
def test_torchscript_round_trip_without_prosky(tmp_path, mode):
    config = make_config()
    genomes = [g for g in random_genomes(config, 12, seed=11) if len(g.nodes) > 3]
    genome = genomes[0]
    net = compile_genome(genome, config, dtype=F64)
    x = torch.rand(5, 4, dtype=F64)
    exported = torch.jit.script(net) if mode == "script" else torch.jit.trace(net, x)
    path = tmp_path / "net.pt"
    torch.jit.save(exported, str(path))
    loaded = torch.jit.load(str(path))
    torch.testing.assert_close(loaded(x), net(x), rtol=0, atol=0)
    torch.save(x, tmp_path / "x.pt")
    code = ("import sys; sys.modules['prosky'] = None; "
            f"sys.path = [p for p in sys.path if p not in ('', {str(REPO)!r})]; import torch; "
            "m = torch.jit.load('net.pt'); torch.save(m(torch.load('x.pt')), 'y.pt'); "
            "assert 'prosky' not in [k.split('.')[0] for k, v in sys.modules.items() if v is not None]")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, check=True, timeout=120)
    torch.testing.assert_close(torch.load(tmp_path / "y.pt"), net(x), rtol=0, atol=0)


def test_unknown_activation_is_rejected():
    config = make_config(("identity", "relu"), ("sum",))
    g = edge_case_genome("sigmoid", "sum")  # sigmoid is not among this config's options
    with pytest.raises(ValueError, match="options"):
        compile_population([g], config)
    assert math.isfinite(float(compile_genome(g, config)(torch.zeros(1, 4)).sum()))


def output_source_genome() -> Genome:
    """Output 0 feeds hidden 10, which feeds output 1 (NEAT's mutations never make an output a source)."""
    g = edge_case_genome("relu", "sum")
    g.connections[(0, 10)] = ConnectionGene((0, 10), -0.8, True, 99)
    return g


def test_output_sources_switch_to_the_full_layout_and_match_reference():
    """Sum path: with hidden-only sources the hidden passes read the hidden slots alone; a genome fed
    from an output switches to the [N, N] layout for good. Both layouts, eager and compiled, equal the
    per-node reference."""
    config = make_config(("identity", "relu"), ("sum",))
    genomes = random_genomes(config, 12, seed=21)
    x = torch.rand(12, 3, 4, dtype=F64) * 2 - 1
    pop = compile_population(genomes, config, dtype=F64)
    fn = torch.compile(population_forward, fullgraph=True, dynamic=False)

    def check(gs):
        for out in (pop(x), fn(x, pop.params(), pop.spec)):
            for i, g in enumerate(gs):
                ref = reference(g, config, x[i])
                if ref is not None:
                    close(out[i], ref)

    assert pop.spec.hidden_sources and pop.hidden_weight.shape[1] == pop.hidden
    check(genomes)
    mixed = genomes[:11] + [output_source_genome()]
    assert pop.load(mixed) is True  # a new layout: new tensors
    assert not pop.spec.hidden_sources and pop.hidden_weight.shape[1] == pop.capacities["nodes"]
    check(mixed)
    assert pop.load(genomes) is False and not pop.spec.hidden_sources  # no flip back
    check(genomes)


def test_modules_name_a_wrong_observation():
    """An observation of another width would be read as node values (an extra column as output 0), one
    of another shape or dtype fail deep inside torch: both modules say what they expect instead."""
    config = make_config(("relu",), ("sum",))
    genomes = random_genomes(config, 3, seed=1)
    n_in = config.genome.num_inputs
    one = compile_genome(genomes[0], config)
    for module in (one, torch.jit.script(one)):
        with pytest.raises(Exception, match=rf"obs: expected shape \[B, {n_in}\], got \[2, {n_in + 1}\]"):
            module(torch.zeros(2, n_in + 1))
    batched = PopulationModule(genomes, config)
    for obs, message in ((torch.zeros(2, 4, n_in), r"obs: expected shape \[3, E, "),
                         (torch.zeros(3, 4, n_in + 1), r"obs: expected shape \[3, E, "),
                         (torch.zeros(5, n_in), r"obs: expected shape \[3, E, "),
                         (torch.zeros(3, 4, n_in, dtype=torch.float64), "obs: expected torch.float32")):
        with pytest.raises(ValueError, match=message):
            batched(obs)
    assert batched(torch.zeros(6, n_in)).shape == (3, 2, config.genome.num_outputs)


def test_compile_population_stays_the_function_once_the_trainer_is_imported():
    """The batched module's file must not share the function's name: importing it would rebind
    prosky.neat.compile_population to the module (the README's `from prosky.neat import ...`)."""
    code = ("import prosky.train.neat_trainer, prosky.neat.batched_population\n"
            "from prosky.neat import compile_population\n"
            "assert callable(compile_population) and compile_population.__name__ == 'compile_population'")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO)


def test_population_module_refuses_a_non_float_dtype():
    cfg = make_config()
    genomes = random_genomes(cfg, 3, seed=0)
    for dtype in (torch.int64, torch.bool):
        with pytest.raises(ValueError, match="dtype: must be a floating-point dtype"):
            compile_population(genomes, cfg, dtype=dtype)
