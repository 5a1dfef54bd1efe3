"""Planning a population for the padded tensors: required nodes, depths and edge slots of every genome.

``plan_population`` takes a few Python passes over the connection genes, then does the rest with
numpy over the whole population; ``plan_genome`` is the per-genome reference it agrees with.
``_capacity`` is the doubling rule of the padded sizes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np


def _capacity(need: int, current: int) -> int:
    """current if need fits, else current doubled until it does."""
    cap = current
    while cap < need:
        cap = max(1, 2 * cap)
    return cap


class _Plan(NamedTuple):
    hidden: list[int]  # required hidden node keys, in slot order
    depth: int  # longest input -> output path, counted in nodes
    fan_in: int  # most incoming connections from non-input nodes
    incoming: dict[int, list[tuple[int, float]]]  # node -> [(source key, weight)]


def plan_genome(genome: Any, input_keys: Sequence[int], output_keys: Sequence[int]) -> _Plan:
    """Required nodes, depth and incoming enabled connections of one genome (neat-python pruning)."""
    inputs = set(input_keys)
    incoming: dict[int, list[tuple[int, float]]] = {}
    for key, c in genome.connections.items():
        if c.enabled:
            links = incoming.get(key[1])
            if links is None:
                incoming[key[1]] = [(key[0], c.weight)]
            else:
                links.append((key[0], c.weight))
    for i in inputs:
        incoming.pop(i, None)
    preds = {n: [a for a, _ in links if a not in inputs] for n, links in incoming.items()}
    depth: dict[int, int] = {}
    on_path: set[int] = set()
    cycle = "genome: the enabled connections feeding the outputs contain a cycle"
    for o in output_keys:  # iterative DFS: depth = 1 + deepest non-input predecessor
        stack = [(o, False)]
        while stack:
            n, done = stack.pop()
            if n in depth:
                continue
            ps = preds.get(n, ())
            if done:
                on_path.discard(n)
                depth[n] = 1 + max([depth[a] for a in ps], default=0)
                continue
            if n in on_path:
                raise ValueError(cycle)
            on_path.add(n)
            stack.append((n, True))
            for a in ps:
                if a in on_path:
                    raise ValueError(cycle)
                if a not in depth:
                    stack.append((a, False))
    nodes = genome.nodes
    for n in depth:
        if n not in nodes:
            raise ValueError(f"genome: connection references node {n}, which has no node gene"
                             + (" (negative keys are inputs: a genome of another config?)" if n < 0 else ""))
    out_set = set(output_keys)
    hidden = sorted(n for n in depth if n not in out_set)
    fan_in = max([len(preds.get(n, ())) for n in depth], default=0)
    return _Plan(hidden, max(depth.values()), fan_in, {n: incoming.get(n, []) for n in depth})


class _ObjectGenomes:
    """Object-engine genomes as ``plan_population`` reads them (a table engine's ``GenomeRows`` reads
    the same way from its arrays)."""

    def __init__(self, genomes: Sequence[Any]) -> None:
        self.genomes = genomes

    def enabled_edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(enabled connections per genome [P], source [E], target [E], weight [E]), genome-major.

        Two Python passes over the connection genes keep the enabled ones' keys and weights; the rest
        of the work sees only live edges (late in a run most genes are disabled: about 8 of 345 per
        genome in the published experiment)."""
        conns = [g.connections for g in self.genomes]
        keys = [[k for k, c in cs.items() if c.enabled] for cs in conns]
        counts = np.fromiter(map(len, keys), np.int64, len(conns))
        E = int(counts.sum())
        weight = np.fromiter([c.weight for cs in conns for c in cs.values() if c.enabled], np.float64, E)
        src = np.fromiter([a for ks in keys for a, _ in ks], np.int64, E)
        dst = np.fromiter([b for ks in keys for _, b in ks], np.int64, E)
        return counts, src, dst, weight

    def node_genes(self, p: np.ndarray, keys: np.ndarray, act_id: dict[str, int], agg_id: dict[str, int]):
        """(found, bias, response, activation id, aggregation id) of node ``keys[i]`` of genome ``p[i]``;
        ids are -1 where the name is not in act_id / agg_id."""
        nodes = [g.nodes for g in self.genomes]
        genes = [nodes[a].get(k) for a, k in zip(p.tolist(), keys.tolist(), strict=True)]
        found = np.fromiter((ng is not None for ng in genes), bool, len(genes))
        genes = [ng for ng in genes if ng is not None] if not found.all() else genes
        M = len(found)
        out = [np.zeros(M), np.ones(M), np.full(M, -1, np.int64), np.full(M, -1, np.int64)]
        at = np.flatnonzero(found)
        acts, aggs = {ng.activation for ng in genes}, {ng.aggregation for ng in genes}
        out[0][at] = np.fromiter([ng.bias for ng in genes], np.float64, len(genes))
        out[1][at] = np.fromiter([ng.response for ng in genes], np.float64, len(genes))
        out[2][at] = (act_id.get(next(iter(acts)), -1) if len(acts) == 1 else
                      np.fromiter([act_id.get(ng.activation, -1) for ng in genes], np.int64, len(genes)))
        out[3][at] = (agg_id.get(next(iter(aggs)), -1) if len(aggs) == 1 else
                      np.fromiter([agg_id.get(ng.aggregation, -1) for ng in genes], np.int64, len(genes)))
        return (found, *out)

    def node_names(self, p: int, key: int) -> tuple[str, str]:
        """(activation, aggregation) of node ``key`` of genome ``p``."""
        ng = self.genomes[p].nodes[key]
        return ng.activation, ng.aggregation


_DENSE_LIMIT = 1 << 22  # largest key range / node-code space looked up through a dense table
_CYCLE = "genome: the enabled connections feeding the outputs contain a cycle"


class _KeyMap:
    """int keys -> int values (-1 where absent), for queries within [lo, lo + span)."""

    def __init__(self, keys: np.ndarray, values: np.ndarray, lo: int, span: int) -> None:
        self.lo = lo
        if span <= _DENSE_LIMIT:  # a dense table: gathers are far cheaper than searchsorted
            self.table: np.ndarray | None = np.full(span, -1, np.int64)
            self.table[keys - lo] = values
        else:
            self.table = None
            order = np.argsort(keys, kind="stable")
            self.keys, self.values = keys[order], values[order]

    def __call__(self, query: np.ndarray) -> np.ndarray:
        if self.table is not None:
            return self.table[query - self.lo]
        if not len(self.keys):
            return np.full(len(query), -1, np.int64)
        pos = np.minimum(np.searchsorted(self.keys, query), len(self.keys) - 1)
        return np.where(self.keys[pos] == query, self.values[pos], -1)


class _PopulationPlan(NamedTuple):
    """Everything ``_fill`` writes, for all P genomes at once (flat numpy arrays, genome-major)."""

    population: int
    hidden: int  # most required hidden nodes of a genome
    depth: int  # deepest genome (>= 1)
    fan_in: int  # most incoming non-input connections of a required node
    node_p: np.ndarray  # [M] genome of each required node, in (genome, slot) order
    node_slot: np.ndarray  # [M] its slot: outputs 0..n_out-1, then hidden nodes by ascending key
    bias: np.ndarray  # [M] float64
    response: np.ndarray  # [M] float64
    activation: np.ndarray  # [M] int64 ids
    aggregation: np.ndarray  # [M] int64 ids
    in_p: np.ndarray  # [I] genome of each input edge into a required node
    in_col: np.ndarray  # [I] input column
    in_slot: np.ndarray  # [I] target node slot
    in_w: np.ndarray  # [I] weight
    in_resp: np.ndarray  # [I] target node's response
    h_p: np.ndarray  # [H] genome of each hidden edge into a required node
    h_src: np.ndarray  # [H] source slot
    h_slot: np.ndarray  # [H] target slot
    h_k: np.ndarray  # [H] position among the target's hidden edges (connection order)
    h_w: np.ndarray  # [H] weight
    h_resp: np.ndarray  # [H] target node's response


def plan_population(genomes: Sequence[Any], input_keys: Sequence[int], output_keys: Sequence[int],
                    act_id: dict[str, int], agg_id: dict[str, int]) -> _PopulationPlan:
    """What ``plan_genome`` finds, for all genomes at once and vectorised, plus node genes and edges.

    Same pruning, depth, slots and errors as per-genome ``plan_genome`` (the first failing genome
    raises; within a genome a cycle is reported before a missing node gene; unsupported
    activations/aggregations only once every genome's structure checked out). Python reads each
    connection gene twice (for the enabled keys, then the enabled weights); the graph work is numpy
    over all genomes.
    """
    source = genomes if hasattr(genomes, "enabled_edges") else _ObjectGenomes(genomes)
    P, n_out, n_in = len(genomes), len(output_keys), len(input_keys)
    counts, src, dst, weight = source.enabled_edges()
    E = len(src)
    gid = np.repeat(np.arange(P, dtype=np.int64), counts)
    in_keys, out_keys = np.array(input_keys, np.int64), np.array(output_keys, np.int64)
    bounds = np.concatenate([in_keys, out_keys] + ([src.min(keepdims=True), src.max(keepdims=True),
                                                    dst.min(keepdims=True), dst.max(keepdims=True)]
                                                   if E else []))
    lo = int(bounds.min())
    span = int(bounds.max()) - lo + 1  # every key lies in [lo, lo + span)
    column = _KeyMap(in_keys, np.arange(n_in, dtype=np.int64), lo, span)
    src_col = column(src)
    from_input = src_col >= 0
    # (a connection into an input never reaches a required node: no need to drop it)
    hsel = np.flatnonzero(~from_input)  # hidden edges: non-input source
    isel = np.flatnonzero(from_input)
    hs, hd, hg = src[hsel], dst[hsel], gid[hsel]

    # Node codes g * U + u, u = the rank of the key among the output and hidden-edge keys.
    uk = np.unique(np.concatenate([out_keys, hs, hd]))
    U = len(uk)
    rank = _KeyMap(uk, np.arange(U, dtype=np.int64), lo, span)
    out_c = (np.arange(P, dtype=np.int64)[:, None] * U + rank(out_keys)).reshape(-1)  # [P * n_out]
    hs_c, hd_c = hg * U + rank(hs), hg * U + rank(hd)
    codes = None
    if P * U <= _DENSE_LIMIT:  # node index = code
        n_nodes, out_i, hs_i, hd_i = P * U, out_c, hs_c, hd_c
        node_code = np.arange(n_nodes, dtype=np.int64)
    else:  # sparse: only the codes that occur
        codes = np.unique(np.concatenate([out_c, hs_c, hd_c]))
        n_nodes, node_code = len(codes), codes
        out_i, hs_i, hd_i = (np.searchsorted(codes, c) for c in (out_c, hs_c, hd_c))

    # Required nodes: the outputs and everything with a path (through hidden edges) to one.
    req = np.zeros(n_nodes + 1, bool)  # last entry: "no node", always False
    req[out_i] = True
    n_req = int(req.sum())
    while True:
        req[hs_i[req[hd_i]]] = True
        n = int(req.sum())
        if n == n_req:
            break
        n_req = n
    # Depth (longest path in nodes, inputs excluded) by relaxation over the required hidden edges.
    r = np.flatnonzero(req[hd_i])
    order = np.argsort(hd_i[r], kind="stable")
    es, ed = hs_i[r][order], hd_i[r][order]
    d = np.ones(n_nodes + 1, np.int64)
    fan_in, bad = 0, set()
    h_k = np.empty(len(ed), np.int64)
    if len(ed):
        first = np.flatnonzero(np.concatenate([[True], ed[1:] != ed[:-1]]))
        sizes = np.diff(np.append(first, len(ed)))
        fan_in = int(sizes.max())
        h_k[order] = np.arange(len(ed)) - np.repeat(first, sizes)  # rank among the target's edges
        targets = ed[first]
        rounds = int(np.bincount(node_code[req[:-1]] // U, minlength=P).max()) + 1
        for _ in range(rounds):  # a DAG of m nodes settles within m - 1 rounds
            new = np.maximum(d[targets], np.maximum.reduceat(d[es], first) + 1)
            changed = new != d[targets]
            if not changed.any():
                break
            d[targets] = new
        else:  # still changing: a cycle among those genomes' required nodes
            bad = set((node_code[targets[changed]] // U).tolist())
    depth = int(d[:-1][req[:-1]].max()) if P else 1

    # Slots: outputs first, then each genome's required hidden nodes by ascending key.
    req_hidden = req[:-1].copy()
    req_hidden[out_i] = False
    hid_i = np.flatnonzero(req_hidden)  # sorted by code: genome-major, ascending key
    hid_p = node_code[hid_i] // U
    hid_n = np.bincount(hid_p, minlength=P)
    hid_first = np.cumsum(hid_n) - hid_n
    slot = np.full(n_nodes + 1, -1, np.int64)
    slot[out_i] = np.tile(np.arange(n_out, dtype=np.int64), P)
    slot[hid_i] = n_out + np.arange(len(hid_i), dtype=np.int64) - hid_first[hid_p]

    # Node genes in (genome, slot) order.
    gene_p = np.repeat(np.arange(P, dtype=np.int64), n_out + hid_n)
    outs = np.array(output_keys, np.int64)
    gene_key = np.empty(len(gene_p), np.int64)
    offset = np.arange(P, dtype=np.int64) * n_out + hid_first  # first gene of each genome
    gene_key[(offset[:, None] + np.arange(n_out)).reshape(-1)] = np.tile(outs, P)
    gene_key[offset[hid_p] + n_out + np.arange(len(hid_i)) - hid_first[hid_p]] = uk[node_code[hid_i] % U]
    found, bias, response, act, agg = source.node_genes(gene_p, gene_key, act_id, agg_id)
    missing = np.flatnonzero(~found)
    failing = sorted(bad | ({int(gene_p[missing[0]])} if len(missing) else set()))
    if failing:
        if failing[0] in bad:
            raise ValueError(_CYCLE)
        raise ValueError(f"genome: connection references node {int(gene_key[missing[0]])}, which has no node "
                         "gene")
    unsupported = np.flatnonzero((act < 0) | (agg < 0))
    if len(unsupported):
        i = int(unsupported[0])
        a, g = source.node_names(int(gene_p[i]), int(gene_key[i]))
        raise ValueError(f"genome: node {int(gene_key[i])} uses {a}/{g}, "
                         "not among the config's activation/aggregation options")
    M = len(gene_p)
    gene_node = np.empty(M, np.int64)
    gene_node[(offset[:, None] + np.arange(n_out)).reshape(-1)] = out_i
    gene_node[offset[hid_p] + slot[hid_i]] = hid_i
    resp_of = np.zeros(n_nodes + 1)  # response by node index
    resp_of[gene_node] = response

    # Input edges into required nodes (index n_nodes: not a node).
    ig = gid[isel]
    iu = rank(dst[isel])
    ic = np.where(iu >= 0, ig * U + iu, -1)
    if codes is not None:
        pos = np.minimum(np.searchsorted(codes, ic), n_nodes - 1)
        ic = np.where((ic >= 0) & (codes[pos] == ic), pos, -1)
    ks = np.flatnonzero(req[ic])
    ii, isel = ic[ks], isel[ks]
    hs_r, hd_r = hs_i[r], hd_i[r]
    return _PopulationPlan(
        P, int(hid_n.max(initial=0)), depth, fan_in, node_code[gene_node] // U, slot[gene_node], bias,
        response, act, agg, ig[ks], src_col[isel], slot[ii], weight[isel], resp_of[ii],
        hg[r], slot[hs_r], slot[hd_r], h_k, weight[hsel[r]], resp_of[hd_r])
