"""PopulationModule.load (vectorised over the population) against the original per-genome loader.

``ReferenceModule`` is the loader as first written (the library's per-genome ``plan_genome`` DFS + a
list-built ``_fill``), kept here verbatim in behaviour: every buffer of the fast ``load`` must equal
its buffers exactly (dtype, shape, value, -inf and NaN included), with the same capacities and growth.
"""

from __future__ import annotations

import copy
import importlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from _genomes import edge_case_genome, make_config, random_genomes

from prosky.neat.batched_population import PopulationModule
from prosky.neat.compile import ACTIVATION_NAMES, AGGREGATION_NAMES, RELU, SUM
from prosky.neat.config import Config
from prosky.neat.genes import ConnectionGene, NodeGene
from prosky.neat.genome import Genome

cp = importlib.import_module("prosky.neat.batched_population")
plan = importlib.import_module("prosky.neat.population_plan")
PUBLISHED = Path(__file__).resolve().parents[1] / "prosky" / "data" / "prosky-published.ini"




class ReferenceModule(PopulationModule):
    """PopulationModule with the original load / _fill."""

    def load(self, genomes: Sequence[Any], population: int | None = None) -> bool:
        assert population is None, "the reference loads exactly its genomes"
        plans = [plan.plan_genome(g, self.input_keys, self.output_keys) for g in genomes]
        P = len(genomes)
        hidden = cp._capacity(max((len(p.hidden) for p in plans), default=0), self.hidden)
        fan_in = self.fan_in
        if not self.sum_path:
            fan_in = cp._capacity(max((p.fan_in for p in plans), default=0), self.fan_in)
        depth = cp._capacity(max((p.depth for p in plans), default=1), self.depth)
        out_src = self.output_sources or (self.sum_path and any(
            src in self.output_keys for p in plans for links in p.incoming.values() for src, _ in links))
        grew = self._resize(P, hidden, fan_in, depth, out_src)  # the module's bookkeeping; the fill is ours
        self._reference_fill(genomes, plans)
        return grew

    def _reference_fill(self, genomes: Sequence[Any], plans: list[plan._Plan]) -> None:
        P, N, n_in, K = self.population, self.num_outputs + self.hidden, self.num_inputs, self.fan_in
        col = {k: i for i, k in enumerate(self.input_keys)}
        act_id = {ACTIVATION_NAMES[i]: i for i in self.activations}
        agg_id = {AGGREGATION_NAMES[i]: i for i in self.aggregations}
        bias, resp = [0.0] * (P * N), [0.0] * (P * N)
        act, agg = [self.activations[0]] * (P * N), [SUM] * (P * N)
        in_at, in_w, h_at, h_src, h_w = [], [], [], [], []
        fold = self.sum_path
        for p, (genome, plan) in enumerate(zip(genomes, plans, strict=True)):
            slot = {k: i for i, k in enumerate(self.output_keys)}
            slot.update({k: self.num_outputs + i for i, k in enumerate(plan.hidden)})
            for n, links in plan.incoming.items():
                ng, j = genome.nodes[n], slot[n]
                if ng.activation not in act_id or ng.aggregation not in agg_id:
                    raise ValueError(f"genome: node {n} uses {ng.activation}/{ng.aggregation}, "
                                     "not among the config's activation/aggregation options")
                at = p * N + j
                bias[at], resp[at] = float(ng.bias), float(ng.response)
                act[at], agg[at] = act_id[ng.activation], agg_id[ng.aggregation]
                scale = float(ng.response) if fold else 1.0
                k = 0
                for src, w in links:
                    c = col.get(src)
                    if c is not None:
                        in_at.append((p * n_in + c) * N + j)
                        in_w.append(w * scale)
                    else:
                        h_at.append(at if fold else at * K + k)
                        h_src.append(slot[src])
                        h_w.append(w * scale)
                        k += 1
        f64, long = torch.float64, torch.long
        with torch.no_grad():
            def put(name, fill, at, values, dtype):
                buf = getattr(self, name)
                buf.fill_(fill)
                if at:
                    values = torch.tensor(values, dtype=dtype).to(buf.dtype)
                    buf.view(-1)[torch.tensor(at, dtype=long)] = values

            self.bias.copy_(torch.tensor(bias, dtype=f64).view(P, 1, N))
            act_t = torch.tensor(act, dtype=long).view(P, 1, N)
            self.activation.copy_(act_t)
            self.floor.copy_(torch.where(act_t == RELU, 0.0, float("-inf")))
            put("input_weight", 0.0, in_at, in_w, f64)
            if fold:
                S, first = (N, 0) if self.output_sources else (self.hidden, self.num_outputs)
                flat = [((at // N) * S + s - first) * N + at % N for at, s in zip(h_at, h_src, strict=True)]
                put("hidden_weight", 0.0, flat, h_w, f64)
                return
            self.response.copy_(torch.tensor(resp, dtype=f64).view(P, 1, N))
            self.aggregation.copy_(torch.tensor(agg, dtype=long).view(P, 1, N))
            put("hidden_index", 0, h_at, h_src, long)
            put("hidden_edge_weight", 0.0, h_at, h_w, f64)
            in_pad = [(i // (n_in * N) * N + i % N) * n_in + i // N % n_in for i in in_at]
            put("input_pad", True, in_pad, [False] * len(in_pad), torch.bool)
            width = n_in + K
            edge_pad = [i // n_in * width + i % n_in for i in in_pad]
            edge_pad += [i // K * width + n_in + i % K for i in h_at]
            put("edge_pad", True, edge_pad, [False] * len(edge_pad), torch.bool)


def assert_same(fast: PopulationModule, ref: PopulationModule) -> None:
    """Identical capacities and buffers (dtype, shape, values; NaN == NaN)."""
    assert fast.capacities == ref.capacities
    for name, b in ref.named_buffers():
        a = getattr(fast, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        if a.is_floating_point():
            assert torch.equal(a.isnan(), b.isnan()), name
            a, b = a.nan_to_num(7.0), b.nan_to_num(7.0)
        assert torch.equal(a, b), name


def check_sequence(config: Config, batches: list[list[Genome]], **kwargs: Any) -> None:
    """Construct with the first batch, reload the others: same growth and buffers every time."""
    fast, ref = PopulationModule(batches[0], config, **kwargs), ReferenceModule(batches[0], config, **kwargs)
    assert_same(fast, ref)
    for genomes in batches[1:]:
        assert fast.load(genomes) == ref.load(genomes)
        assert_same(fast, ref)


def published_genomes(n: int, seed: int, max_mutations: int) -> tuple[Config, list[Genome]]:
    config = Config.from_ini(PUBLISHED)
    return config, random_genomes(config, n, seed, max_mutations)


@pytest.mark.parametrize("max_mutations", [0, 3, 60])
def test_published_config_buffers_match_reference(max_mutations):
    config, genomes = published_genomes(50, seed=max_mutations, max_mutations=max_mutations)
    _, more = published_genomes(50, seed=100 + max_mutations, max_mutations=2 * max_mutations + 5)
    check_sequence(config, [genomes, more, genomes, more[:7]])


@pytest.mark.parametrize("options", [(ACTIVATION_NAMES, AGGREGATION_NAMES), (ACTIVATION_NAMES, ("sum",)),
                                     (("identity", "relu"), ("sum",)), (("tanh",), ("max", "mean"))])
def test_random_genomes_match_reference(options):
    config = make_config(*options)
    batches = [random_genomes(config, 40, seed=s, max_mutations=m) for s, m in ((1, 0), (2, 12), (3, 30))]
    batches[1].append(edge_case_genome(options[0][-1], options[1][0]))
    check_sequence(config, batches, min_hidden=1, min_fan_in=1, min_depth=1)
    check_sequence(config, batches[::-1])


def odd_genome(config: Config) -> Genome:
    """Huge and negative hidden keys, edges into inputs, NaN and int weights, int bias, self-fed branch."""
    g = copy.deepcopy(edge_case_genome("identity", "sum"))
    for k, node in list(g.nodes.items()):
        node.activation = config.genome.activation_options[k % len(config.genome.activation_options)]
    big, neg = 10**12, -(10**9)
    g.nodes[big] = NodeGene(big, 2, 1.5, "relu", "sum")
    g.nodes[neg] = NodeGene(neg, -0.3, 0.5, "identity", "sum")
    nan = float("nan")
    extra = [((-2, big), 0.25, True), ((big, 0), nan, True), ((neg, big), 3, True), ((-3, neg), 1.0, True),
             ((0, -1), 5.0, True), ((big, -2), 1.0, True), ((-1, 0), nan, False), ((14, 14), 1.0, True)]
    for i, (key, w, on) in enumerate(extra):
        g.connections[key] = ConnectionGene(key, w, on, 1000 + i)
    return g


@pytest.mark.parametrize("dense_limit", [None, 64])
def test_odd_keys_and_weights_match_reference(monkeypatch, dense_limit):
    if dense_limit is not None:  # force the searchsorted (sparse) paths
        monkeypatch.setattr(plan, "_DENSE_LIMIT", dense_limit)
    for options in ((("identity", "relu"), ("sum",)), (ACTIVATION_NAMES, AGGREGATION_NAMES)):
        config = make_config(*options)
        genomes = random_genomes(config, 12, seed=21, max_mutations=15)
        genomes.insert(3, odd_genome(config))
        check_sequence(config, [genomes, genomes[::-1], [odd_genome(config)]])


def test_empty_population_and_no_connections():
    config = make_config(("identity", "relu"), ("sum",))
    bare = Genome(0)
    for k in config.genome.output_keys:
        bare.nodes[k] = NodeGene(k, 0.5, 1.0, "relu", "sum")
    check_sequence(config, [[bare], [], [bare, bare]])


def test_rows_past_the_genomes_copy_the_last_one():
    """load(genomes, population=R) equals loading the genomes plus R - P copies of the last one, also
    into a module whose buffers already held other genomes; too few rows, or rows without a genome, are
    refused."""
    config, genomes = published_genomes(9, seed=4, max_mutations=20)
    _, other = published_genomes(12, seed=5, max_mutations=20)
    copies = PopulationModule(genomes + [genomes[-1]] * 3, config)
    rows = PopulationModule(genomes, config, population=12)
    assert rows.capacities == copies.capacities
    reused = PopulationModule(other, config)  # 12 rows of other genomes, then reloaded
    reused.load(genomes, population=12)
    reused.load(genomes, population=np.int64(12))  # numpy integers too
    for module in (rows, reused):
        for (name, want), got in zip(copies.named_buffers(), module.buffers(), strict=True):
            assert torch.equal(got, want), name
    for bad in (8, True, 2.0):
        with pytest.raises(ValueError, match="population: must be an integer >= the 9 genomes"):
            rows.load(genomes, population=bad)
    with pytest.raises(ValueError, match="no copies of none"):
        PopulationModule([], config, population=2)
    with pytest.raises(TypeError, match=r"^config: expected a prosky.neat.Config .*got str$"):
        PopulationModule(genomes, "prosky-published.ini")
    empty = PopulationModule([], config)  # a tested case of load; its forward names the problem
    for obs in (torch.zeros(0, 1, 11), torch.zeros(3, 11)):
        with pytest.raises(ValueError, match=r"^obs: the module holds no genomes"):
            empty(obs)


def test_errors_match_reference_and_leave_module_unchanged():
    config = make_config(("identity", "relu"), ("sum",))
    good = random_genomes(config, 4, seed=30, max_mutations=5)
    cyc = edge_case_genome("relu")
    cyc.connections[(1, 11)] = ConnectionGene((1, 11), 1.0, True, 99)  # 11 -> 10 -> 1 -> 11
    missing = edge_case_genome("relu")
    missing.connections[(77, 2)] = ConnectionGene((77, 2), 1.0, True, 98)  # 77 has no node gene
    unknown = edge_case_genome("sigmoid")
    harmless = edge_case_genome("relu")  # a cycle that feeds no output is fine
    harmless.connections[(14, 12)] = ConnectionGene((14, 12), 1.0, True, 97)
    fast = PopulationModule(good, config)
    before = {k: v.clone() for k, v in fast.named_buffers()}
    cases = ((cyc, "cycle"), (missing, "no node gene"), (unknown, "options"),
             ([missing, cyc], "no node gene"), ([cyc, missing], "cycle"),
             ([unknown, missing], "no node gene"))
    for bad, match in cases:
        batch = good + (bad if isinstance(bad, list) else [bad])
        with pytest.raises(ValueError, match=match) as err:
            ReferenceModule(batch, config)
        with pytest.raises(ValueError, match=match) as err_fast:
            fast.load(batch)
        assert str(err_fast.value) == str(err.value)
        assert all(torch.equal(v, before[k]) for k, v in fast.named_buffers())
    check_sequence(config, [good + [harmless]])
