"""Which of neat-python 0.92's rules lifts R_min = 2: the table engine with one 0.92 rule swapped in.

    python benchmarks/exp_neat092_rules.py --rule RULE [--rmin 2] [--seeds 10]
        [--generations 1000] [--marks 300] [--out runs/exp_neat092_RULE.json]

neat-python 0.92 (the release of the published code's time) evolves the published experiment's
R_min = 2 champions far above neat-python 2.0 and prosky's engines run by 2.0's rules
(`bench_quality.py --engine neat-python` with 0.92 first on the path; benchmarks/MEASUREMENTS.md).
Among the rules 2.0 changed, this swaps one into prosky's table engine for the run and scores the
champions as bench_quality does. The breeding rules but `enabled` are patches for the run: of
`prosky.neat.tables.variation` (its `draw_source`, `SPLIT_NODE_BIAS` and `_matches`) and of
`InnovationTracker.split_node_key` (`feed-forward` patches the evaluation instead); `enabled` is the
config's `enabled_crossover_disable_prob` (0 for the rules that take it, 2.0's 0.75 for the
others; the trainer's default for the published INI is 0 since this experiment):

- `none`: neat-python 2.0's rules throughout.

- `sources`: add-connection draws its source among every node gene (outputs included) and the
  inputs, as 0.92 does, instead of among the hidden nodes and the inputs; output -> output draws are
  still rejected, so an output may now feed a hidden node.
- `split-bias`: the node that splits a connection keeps its freshly drawn bias, as in 0.92, instead of
  starting at bias 0.
- `crossover`: connection genes pair up by key alone (0.92 has no innovation numbers), and a child's
  `enabled` is the one attribute drawn 50/50 from either parent like any other, where 2.0 disables
  it with p = 0.75 whenever either parent's copy is disabled.
  `crossover-pairing` and `crossover-enabled` swap in one of those two halves only.
- `all`: the three together (sources, split-bias, crossover).
- `feed-forward`: the networks evaluated as 0.92's `FeedForwardNetwork` evaluates them (breeding by
  the trainer's default rules, `enabled` 50/50): 0.92's `feed_forward_layers` admits a node only once
  it has an enabled input and all its inputs are computed, so a node without enabled inputs, and
  every node it feeds, is never evaluated and an output among them reads 0.0, where 2.0 evaluates a
  node without inputs as act(bias) (relu/identity configs only; checked against a verbatim port of
  0.92's layering on thinned genomes before the run).
- `split-keys`: every split of a connection gets a fresh node key, as 0.92's (and 2.0's) global node
  indexer gives, instead of the tracker's one key for the same split within a generation.
- `0.92`: every rule above at once (sources, split-bias, crossover, feed-forward, split-keys): the
  table engine as close to 0.92 as these patches take it.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_quality  # noqa: E402

import prosky.neat.batched_population as batched_population  # noqa: E402
import prosky.train.run_neat as run_neat  # noqa: E402
from prosky.neat.compile import ACTIVATION_NAMES, IDENTITY, RELU, name_id  # noqa: E402
from prosky.neat.innovation import InnovationTracker  # noqa: E402
from prosky.neat.population_plan import _ObjectGenomes  # noqa: E402
from prosky.neat.tables import variation  # noqa: E402
from prosky.neat.tables.variation import conn_index  # noqa: E402
from prosky.sim import presets  # noqa: E402
from prosky.train.neat_trainer import NeatTrainer, neat_config_for  # noqa: E402


def draw_source_092(nodes, config, rng):
    """`variation.draw_source` by 0.92's rule: any node gene (outputs first in rank order, as 0.92 lists
    `self.nodes`) or input."""
    sources = nodes + list(config.input_key_tuple)
    return sources[int(rng.integers(len(sources)))]


def fresh_split_key(self, connection, taken):
    """`InnovationTracker.split_node_key` as 0.92 keys a split: a node key never handed out before."""
    return self.new_node_key()


def _matches_092(t, rows, other, distinct, slot, kind):
    """`variation._matches` pairing connection genes by key alone (`variation.crossover`, its only
    caller, then crosses as 0.92 pairs)."""
    block = getattr(t, f"{kind}_rank")[rows]
    index = conn_index(other, distinct) if kind == "c" else variation.node_index(other, distinct)
    at = index.cells(slot[:, None], block)
    cells = np.flatnonzero(at >= 0)
    return cells, at.reshape(-1)[cells]


def computable_092(edges, inputs: set[int]) -> set[int]:
    """The nodes 0.92's `feed_forward_layers` ever puts in a layer (required or not, which does not
    change an output): those with an enabled input whose inputs are all inputs or such nodes."""
    incoming: dict[int, list[int]] = {}
    for a, b in edges:
        if b not in inputs:
            incoming.setdefault(b, []).append(a)
    done: set[int] = set()
    grew = True
    while grew:
        grew = False
        for n, sources in incoming.items():
            if n not in done and all(a in inputs or a in done for a in sources):
                done.add(n)
                grew = True
    return done


class Genomes092:
    """A population as `plan_population` reads it, with 0.92's network: enabled connections into nodes
    0.92 never evaluates dropped, and those outputs' bias 0 (so relu/identity read 0.0 there)."""

    def __init__(self, genomes, input_keys, output_keys) -> None:
        self.source = genomes if hasattr(genomes, "enabled_edges") else _ObjectGenomes(genomes)
        self.size, self.inputs, self.outputs = len(genomes), set(input_keys), list(output_keys)
        self.unfed: list[set[int]] = []

    def __len__(self) -> int:
        return self.size

    def enabled_edges(self):
        counts, src, dst, weight = self.source.enabled_edges()
        keep, kept = np.zeros(len(src), bool), np.zeros(len(counts), np.int64)
        start = 0
        for p, c in enumerate(counts.tolist()):
            d = dst[start : start + c].tolist()
            done = computable_092(zip(src[start : start + c].tolist(), d, strict=True), self.inputs)
            keep[start : start + c] = [b in done for b in d]
            kept[p] = keep[start : start + c].sum()
            self.unfed.append({o for o in self.outputs if o not in done})
            start += c
        return kept, src[keep], dst[keep], weight[keep]

    def node_genes(self, p, keys, act_id, agg_id):
        found, bias, response, act, agg = self.source.node_genes(p, keys, act_id, agg_id)
        zero = [k in self.unfed[q] for q, k in zip(p.tolist(), keys.tolist(), strict=True)]
        return found, np.where(zero, 0.0, bias), response, act, agg

    def node_names(self, p, key):
        return self.source.node_names(p, key)


PLAN_2_0, COMPILE_2_0 = batched_population.plan_population, run_neat.compile_genome


def plan_population_092(genomes, input_keys, output_keys, act_id, agg_id):
    """`plan_population` of the 0.92 network (`Genomes092`)."""
    return PLAN_2_0(Genomes092(genomes, input_keys, output_keys), input_keys, output_keys, act_id, agg_id)


def compile_genome_092(genome, config, *args, **kwargs):
    """`compile_genome` of the 0.92 network of one genome (the champion's episode)."""
    gc = config.genome
    g = copy.deepcopy(genome)
    enabled = [k for k, c in g.connections.items() if c.enabled]
    done = computable_092(enabled, set(gc.input_key_tuple))
    for key in enabled:
        if key[1] not in done:
            g.connections[key].enabled = False
    for o in gc.output_key_tuple:
        if o not in done:
            g.nodes[o].bias = 0.0
    return COMPILE_2_0(g, config, *args, **kwargs)


def activate_092(genome, config, x: list[float]) -> list[float]:
    """neat-python 0.92's `required_for_output`, `feed_forward_layers` and `FeedForwardNetwork.activate`,
    ported line for line onto prosky genomes (relu nodes)."""
    gc = config.genome
    inputs, outputs = list(gc.input_key_tuple), list(gc.output_key_tuple)
    connections = [k for k, c in genome.connections.items() if c.enabled]
    required, s = set(outputs), set(outputs)
    while 1:
        t = set(a for (a, b) in connections if b in s and a not in s)
        if not t:
            break
        layer_nodes = set(n for n in t if n not in inputs)
        if not layer_nodes:
            break
        required, s = required | layer_nodes, s | t
    layers, s = [], set(inputs)
    while 1:
        c = set(b for (a, b) in connections if a in s and b not in s)
        t = set(n for n in c if n in required and all(a in s for (a, b) in connections if b == n))
        if not t:
            break
        layers.append(t)
        s = s | t
    values = dict((k, 0.0) for k in inputs + outputs)
    values.update(zip(inputs, x, strict=True))
    for layer in layers:
        for n in layer:
            ng = genome.nodes[n]
            total = sum(values[a] * genome.connections[(a, b)].weight for (a, b) in connections if b == n)
            values[n] = max(0.0, ng.bias + ng.response * total)
    return [values[k] for k in outputs]


def check_feed_forward_092(config) -> None:
    """The 0.92 network against `activate_092` on genomes of a short run with 3 of every 4 enabled
    connections disabled (so that nodes without inputs occur), float64; raises if it differs, or if
    the thinned genomes do not tell 0.92's network from 2.0's."""
    acts = {name_id(a, ACTIVATION_NAMES, "activation") for a in config.genome.activation_options}
    if not acts <= {RELU, IDENTITY} or set(config.genome.aggregation_options) != {"sum"}:
        raise ValueError("--rule feed-forward: supports relu/identity nodes with sum aggregation only")
    scn = presets.reference_code()
    trainer = NeatTrainer(scn, config, [0], compile=False)
    trainer.run(20)
    rng = np.random.default_rng(0)
    genomes = [g.copy() for g in trainer.populations[0].genomes()]
    for g in genomes:
        for c in g.connections.values():
            c.enabled = c.enabled and rng.random() < 0.25
    x = torch.from_numpy(rng.normal(0.0, 30.0, (len(genomes), 4, config.genome.num_inputs)))
    # plan_population is patched here
    ours = batched_population.PopulationModule(genomes, config, dtype=torch.float64)(x)
    batched_population.plan_population = PLAN_2_0
    two = batched_population.PopulationModule(genomes, config, dtype=torch.float64)(x)
    batched_population.plan_population = plan_population_092
    worst = 0.0
    for p, g in enumerate(genomes):
        one = compile_genome_092(g, config, dtype=torch.float64)(x[p])
        for e in range(x.shape[1]):
            ref = torch.tensor(activate_092(g, config, x[p, e].tolist()), dtype=torch.float64)
            worst = max(worst, float((ours[p, e] - ref).abs().max()), float((one[e] - ref).abs().max()))
    differ = int((ours != two).any(-1).any(-1).sum())
    if worst > 1e-9 or not differ:
        raise AssertionError(f"feed-forward rule: largest difference from 0.92's network {worst:.3g}; "
                             f"{differ} of {len(genomes)} genomes differ from 2.0's network")
    print(f"feed-forward rule: 0.92's network on {len(genomes)} thinned genomes (largest difference "
          f"{worst:.1e}; {differ} of them differ from 2.0's network)", flush=True)


RULES = {"none": [], "sources": [("draw_source", draw_source_092)],
         "split-bias": [("SPLIT_NODE_BIAS", None)], "crossover-pairing": [("_matches", _matches_092)],
         "crossover-enabled": [], "crossover": [("_matches", _matches_092)]}
RULES["all"] = [p for rule in list(RULES.values()) for p in rule]
RULES["feed-forward"] = []  # patches batched_population and run_neat, not variation (main)
RULES["split-keys"] = []  # patches InnovationTracker (main)
RULES["0.92"] = RULES["all"]  # and the two above (main)
ENABLED_5050 = ("crossover-enabled", "crossover", "all", "feed-forward", "0.92")
"""The rules with 0.92's `enabled` draw, now the config's `enabled_crossover_disable_prob = 0` (the
others run at neat-python 2.0's 0.75)."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rule", choices=tuple(RULES), required=True)
    ap.add_argument("--rmin", type=float, default=2.0)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--generations", type=int, default=1000)
    ap.add_argument("--marks", type=int, nargs="*", default=[300])
    ap.add_argument("--out", default=None, help="default: runs/exp_neat092_RULE.json")
    args = ap.parse_args()
    if args.seeds < 1 or args.generations < 1:
        ap.error("--seeds and --generations must be >= 1")
    torch.set_num_threads(1)
    for name, patch in RULES[args.rule]:  # looked up in variation's globals at each call
        setattr(variation, name, patch)
    if args.rule in ("split-keys", "0.92"):
        InnovationTracker.split_node_key = fresh_split_key
    if args.rule in ("feed-forward", "0.92"):  # looked up in those modules' globals at each call
        batched_population.plan_population = plan_population_092
        run_neat.compile_genome = compile_genome_092
        check_feed_forward_092(neat_config_for(presets.reference_code()))
    out = Path(args.out or f"runs/exp_neat092_{args.rule}.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    rows = []
    disable_prob = 0.0 if args.rule in ENABLED_5050 else 0.75
    for row in bench_quality.run(args.rmin, args.seeds, args.generations, True, marks=tuple(args.marks),
                                 disable_prob=disable_prob):
        row["rule_from_0.92"] = args.rule
        rows.append(row)
        print(f"{args.rule}: R_min {args.rmin}, generation {row['generations']}: {row['mean_gbps']:.2f} +- "
              f"{row['std_gbps']:.2f} (worst {row['min_gbps']:.2f}, best {row['max_gbps']:.2f}; published "
              f"{row['published_gbps']}), {row['train_s']:.0f} s", flush=True)
        out.write_text(json.dumps({"rows": rows}, indent=1))


if __name__ == "__main__":
    main()
