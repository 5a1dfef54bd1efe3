"""Which of neat-python 0.92's rules lifts R_min = 2: the table engine with one 0.92 rule swapped in.

    python benchmarks/exp_neat092_rules.py --rule RULE [--rmin 2] [--seeds 10]
        [--generations 1000] [--marks 300] [--out runs/exp_neat092_RULE.json]

neat-python 0.92 (the release of the published code's time) evolves the published experiment's
R_min = 2 champions far above neat-python 2.0 and prosky's engines run by 2.0's rules
(`bench_quality.py --engine neat-python` with 0.92 first on the path; benchmarks/MEASUREMENTS.md).
Among the rules 2.0 changed, this swaps one into prosky's table engine for the run and scores the
champions as bench_quality does. Every rule but `enabled` is a patch of `prosky.neat.tables.variation`
for the run; `enabled` is the config's `enabled_crossover_disable_prob` (0 for the rules that take it,
2.0's 0.75 for the others; the trainer's default for the published INI is 0 since this experiment):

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
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_quality  # noqa: E402

from prosky.neat.tables import variation  # noqa: E402
from prosky.neat.tables.variation import (  # noqa: E402
    RowNodes,
    _creates_cycle,
    _new_node,
    _outputs,
    _row_nodes,
    _set_connection,
    bool_init,
    conn_index,
    float_init,
)


def add_connection_092(t, row, config, tracker, rng):
    """`variation.add_connection` with 0.92's sources: any node gene (outputs first in rank order,
    as 0.92 lists `self.nodes`) or input."""
    nodes = _row_nodes(t, row)
    if not nodes:
        return None
    out_node = nodes[int(rng.integers(len(nodes)))]
    sources = nodes + list(config.input_key_tuple)
    in_node = sources[int(rng.integers(len(sources)))]
    key = (in_node, out_node)
    rank = t.conn_rank.get(key)
    pos = -1 if rank is None else t.conn_pos(row, rank)
    if pos >= 0:
        if config.surer:
            t.c_en[row, pos] = True
        return None
    outputs = _outputs(config)
    if in_node in outputs and out_node in outputs:
        return None
    if config.feed_forward and _creates_cycle(t, row, key, config):
        return None
    a = config.attrs
    number = tracker.get_innovation_number(in_node, out_node, "add_connection")
    _set_connection(t, row, key, float(float_init(a["weight"], rng)), bool_init(a["enabled"], rng), number)
    return key


def add_node_092(t, row, config, tracker, rng):
    """`variation.add_node` without resetting the new node's bias to 0."""
    n = int(t.c_len[row])
    if not n:
        if config.surer:
            variation.add_connection(t, row, config, tracker, rng)
        return None
    j = int(rng.integers(n))
    rank = t.c_rank[row, j]
    i, o, w = int(t.conn_in[rank]), int(t.conn_out[rank]), float(t.c_w[row, j])
    key = tracker.split_node_key((i, o), RowNodes(t, row))
    _new_node(t, row, key, config, rng)
    t.c_en[row, j] = False
    _set_connection(t, row, (i, key), 1.0, True, tracker.get_innovation_number(i, key, "add_node_in"))
    _set_connection(t, row, (key, o), w, True, tracker.get_innovation_number(key, o, "add_node_out"))
    return key


def _matches_092(t, rows, other, distinct, slot, kind):
    """`variation._matches` pairing connection genes by key alone (`variation.crossover`, its only
    caller, then crosses as 0.92 pairs)."""
    block = getattr(t, f"{kind}_rank")[rows]
    index = conn_index(other, distinct) if kind == "c" else variation.node_index(other, distinct)
    at = index.cells(slot[:, None], block)
    cells = np.flatnonzero(at >= 0)
    return cells, at.reshape(-1)[cells]


RULES = {"none": [], "sources": [("add_connection", add_connection_092)],
         "split-bias": [("add_node", add_node_092)], "crossover-pairing": [("_matches", _matches_092)],
         "crossover-enabled": [], "crossover": [("_matches", _matches_092)]}
RULES["all"] = [p for rule in list(RULES.values()) for p in rule]
ENABLED_5050 = ("crossover-enabled", "crossover", "all")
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
