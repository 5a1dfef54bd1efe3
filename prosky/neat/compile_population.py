"""P genomes as one batched torch forward over fixed, padded capacities that can be reloaded in place.

Layout: every genome gets N = num_outputs + hidden capacity node slots (outputs first, in
output_keys order, then its required hidden nodes). All nodes are recomputed together
``depth`` times from the inputs: after pass d every node whose longest path from the inputs has
d nodes is exact, so ``depth`` >= the deepest genome gives the reference values (extra passes
reproduce the same fixed point). Sum-only configs (the fast path) fold the response into the
weights and take one ``baddbmm`` per pass on dense [P, N, N] weights (under torch.compile: a
broadcast multiply-sum that inductor fuses, the last pass for the outputs only); other aggregations
gather each node's incoming values ([P, E, N, n_in + fan_in]) and reduce with masks.

``population_forward(obs, params, spec)`` is the pure function (torch.compile fullgraph-safe,
dynamic=False); ``PopulationModule`` owns the tensors, and ``load(genomes)`` rewrites them in place
while the capacities suffice (capacities double when exceeded, and only then do shapes change).
``load`` plans the whole population at once (``plan_population``: a few Python passes over the
connection genes, then numpy); ``plan_genome`` is the per-genome reference it agrees with.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import torch
from torch import Tensor, nn

from prosky.neat.compile import (
    ACTIVATION_NAMES,
    AGGREGATION_NAMES,
    IDENTITY,
    RELU,
    SUM,
    activate_nodes,
    aggregate_nodes,
    genome_config,
    name_id,
)


class PopulationParams(NamedTuple):
    """The tensors of a loaded population (P genomes, N node slots, K hidden fan-in slots)."""

    bias: Tensor  # [P, 1, N]
    input_weight: Tensor  # [P, n_in, N]; sum path: response * w
    hidden_weight: Tensor  # [P, N, N] (source slot, node slot); sum path only, else [P, 0, 0]
    activation: Tensor  # [P, 1, N] long, ids of ACTIVATION_NAMES
    floor: Tensor  # [P, 1, N]: 0 for relu, -inf for identity (identity/relu-only configs)
    response: Tensor  # [P, 1, N]; general path
    aggregation: Tensor  # [P, 1, N] long, ids of AGGREGATION_NAMES; general path
    hidden_index: Tensor  # [P, 1, N * K] long, source slot of each hidden edge; general path
    hidden_edge_weight: Tensor  # [P, 1, N, K]; general path
    input_pad: Tensor  # [P, 1, N, n_in] bool, True where no connection; general path
    edge_pad: Tensor  # [P, 1, N, n_in + K] bool; general path


class PopulationSpec(NamedTuple):
    """The static part of the forward: changing any field means a new torch.compile graph."""

    num_outputs: int
    depth: int
    activations: tuple[int, ...]
    aggregations: tuple[int, ...]


def _activate(z: Tensor, p: PopulationParams, spec: PopulationSpec, nodes: int | None = None) -> Tensor:
    """Per-node activation of z [P, E, N] (or of its first ``nodes`` node slots, z [P, E, nodes])."""
    floor, kind = p.floor, p.activation
    if nodes is not None:
        floor, kind = floor[..., :nodes], kind[..., :nodes]
    if set(spec.activations) <= {IDENTITY, RELU}:
        return torch.maximum(z, floor) if RELU in spec.activations else z
    return activate_nodes(z, kind, list(spec.activations))


def _sum_forward_fused(x: Tensor, params: PopulationParams, spec: PopulationSpec) -> Tensor:
    """The sum path written as broadcast-multiply + sum, for torch.compile.

    Inductor fuses each pass (weights, bias, activation) into one loop nest instead of calling an
    external bmm per pass (about 10 us each at P = 50, E = 1); the last pass computes the output
    slots only, so no [..., :num_outputs] copy follows. The same values as the bmm passes up to
    float32 summation order.
    """
    n = spec.num_outputs
    c = params.bias + (x[..., :, None] * params.input_weight[:, None]).sum(-2)  # [P, E, N]
    h = _activate(c, params, spec)
    if spec.depth == 1:
        return h[..., :n]
    w = params.hidden_weight[:, None]  # [P, 1, N (source), N (node)]
    for _ in range(spec.depth - 2):
        h = _activate(c + (h[..., :, None] * w).sum(-2), params, spec)
    return _activate(c[..., :n] + (h[..., :, None] * w[..., :n]).sum(-2), params, spec, n)  # [P, E, n]


def population_forward(obs: Tensor, params: PopulationParams, spec: PopulationSpec) -> Tensor:
    """obs [P, E, n_in] or [P * E, n_in] (genome-major) -> outputs [P, E, n_out]; pure."""
    P = params.bias.shape[0]
    x = obs.reshape(P, -1, obs.shape[-1])  # [P, E, n_in]
    if spec.aggregations == (SUM,):
        if torch.compiler.is_compiling():
            return _sum_forward_fused(x, params, spec)
        c = torch.baddbmm(params.bias, x, params.input_weight)  # [P, E, N], bias + input terms
        h = _activate(c, params, spec)  # [P, E, N]
        for _ in range(spec.depth - 1):
            h = _activate(torch.baddbmm(c, h, params.hidden_weight), params, spec)
        return h[..., : spec.num_outputs]
    E, N = x.shape[1], params.bias.shape[2]
    K = params.hidden_edge_weight.shape[3]
    aggs = list(spec.aggregations)
    v_in = x[:, :, None, :] * params.input_weight.transpose(1, 2)[:, None]  # [P, E, N, n_in]
    s = aggregate_nodes(v_in, params.input_pad, params.aggregation, aggs)  # [P, E, N]
    h = _activate(params.bias + params.response * s, params, spec)
    index = params.hidden_index.expand(P, E, N * K)  # [P, E, N * K]
    for _ in range(spec.depth - 1):
        v_h = h.gather(2, index).view(P, E, N, K) * params.hidden_edge_weight  # [P, E, N, K]
        s = aggregate_nodes(torch.cat([v_in, v_h], 3), params.edge_pad, params.aggregation, aggs)
        h = _activate(params.bias + params.response * s, params, spec)
    return h[..., : spec.num_outputs]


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
            raise ValueError(f"genome: connection references node {n}, which has no node gene")
    out_set = set(output_keys)
    hidden = sorted(n for n in depth if n not in out_set)
    fan_in = max([len(preds.get(n, ())) for n in depth], default=0)
    return _Plan(hidden, max(depth.values()), fan_in, {n: incoming.get(n, []) for n in depth})


_DENSE_LIMIT = 1 << 22  # largest key range / node-code space looked up through a dense table
_DISABLED_BITS = 0x7FF8_D15A_B1ED_0001  # a NaN payload that float arithmetic never creates
_DISABLED = float(np.array(_DISABLED_BITS, np.int64).view(np.float64))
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
    activations/aggregations only once every genome's structure checked out). Python touches each
    connection gene a few times (keys, enabled, weight); the graph work is numpy over all genomes.
    """
    P, n_out, n_in = len(genomes), len(output_keys), len(input_keys)
    conns = [g.connections for g in genomes]
    counts = np.fromiter(map(len, conns), np.int64, P)
    E = int(counts.sum())
    src = np.fromiter([a for cs in conns for a, _ in cs], np.int64, E)
    dst = np.fromiter([b for cs in conns for _, b in cs], np.int64, E)
    # One pass for weight and enabled: a disabled gene reads as a NaN with a payload that no float
    # arithmetic produces (only the bit pattern is compared, so real NaN weights stay weights).
    off = _DISABLED
    weight = np.fromiter([c.weight if c.enabled else off for cs in conns for c in cs.values()],
                         np.float64, E)
    enabled = weight.view(np.int64) != _DISABLED_BITS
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
    live = enabled  # a connection into an input never reaches a required node: no need to drop it
    hsel = np.flatnonzero(live & ~from_input)  # hidden edges: non-input source
    isel = np.flatnonzero(live & from_input)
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
    hidden_keys = uk[node_code[hid_i] % U].tolist()

    # Node genes in (genome, slot) order.
    genes: list[Any] = []
    outs = list(output_keys)
    bounds_l = np.append(hid_first, len(hid_i)).tolist()
    for p, g in enumerate(genomes):
        if p in bad:
            raise ValueError(_CYCLE)
        get = g.nodes.__getitem__
        try:
            genes += map(get, outs)
            genes += map(get, hidden_keys[bounds_l[p]: bounds_l[p + 1]])
        except KeyError as e:
            raise ValueError(f"genome: connection references node {e.args[0]}, which has no node gene"
                             ) from None
    acts, aggs = {ng.activation for ng in genes}, {ng.aggregation for ng in genes}
    if not (acts <= act_id.keys() and aggs <= agg_id.keys()):
        keys = [k for p in range(P) for k in outs + hidden_keys[bounds_l[p]: bounds_l[p + 1]]]
        n, ng = next((k, ng) for k, ng in zip(keys, genes, strict=True)
                     if ng.activation not in act_id or ng.aggregation not in agg_id)
        raise ValueError(f"genome: node {n} uses {ng.activation}/{ng.aggregation}, "
                         "not among the config's activation/aggregation options")
    M = len(genes)
    act = (np.full(M, act_id[next(iter(acts))], np.int64) if len(acts) == 1 else
           np.fromiter([act_id[ng.activation] for ng in genes], np.int64, M))
    agg = (np.full(M, agg_id[next(iter(aggs))], np.int64) if len(aggs) == 1 else
           np.fromiter([agg_id[ng.aggregation] for ng in genes], np.int64, M))
    bias = np.fromiter([ng.bias for ng in genes], np.float64, M)
    response = np.fromiter([ng.response for ng in genes], np.float64, M)
    offset = np.arange(P, dtype=np.int64) * n_out + hid_first  # first gene of each genome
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


class PopulationModule(nn.Module):
    """P genomes as one module: obs [P, E, n_in] or [P * E, n_in] -> outputs [P, E, n_out]."""

    def __init__(self, genomes: Sequence[Any], config: Any, *, min_hidden: int = 8, min_fan_in: int = 4,
                 min_depth: int = 2, dtype: torch.dtype = torch.float32,
                 device: torch.device | str | None = None) -> None:
        super().__init__()
        gc = genome_config(config)
        self.input_keys, self.output_keys = list(gc.input_keys), list(gc.output_keys)
        self.num_inputs, self.num_outputs = len(self.input_keys), len(self.output_keys)
        self.activations = tuple(sorted({name_id(a, ACTIVATION_NAMES, "activation")
                                         for a in gc.activation_options}))
        self.aggregations = tuple(sorted({name_id(a, AGGREGATION_NAMES, "aggregation")
                                          for a in gc.aggregation_options}))
        self.sum_path = self.aggregations == (SUM,)
        if min_hidden < 0 or min_fan_in < 1 or min_depth < 1:
            raise ValueError("min_hidden must be >= 0, min_fan_in and min_depth >= 1")
        self.minimum = {"hidden": min_hidden, "fan_in": min_fan_in, "depth": min_depth}
        self.population, self.hidden, self.depth = 0, min_hidden, min_depth
        self.fan_in = 0 if self.sum_path else min_fan_in
        self._dtype, self._device = dtype, torch.device(device) if device is not None else torch.device("cpu")
        for name in PopulationParams._fields:
            self.register_buffer(name, torch.zeros(0, dtype=dtype, device=self._device))
        self.load(genomes)

    @property
    def capacities(self) -> dict[str, int]:
        """Current padded sizes: population P, node slots N, hidden slots, hidden fan-in K, depth."""
        return {"population": self.population, "nodes": self.num_outputs + self.hidden,
                "hidden": self.hidden, "fan_in": self.fan_in, "depth": self.depth}

    @property
    def spec(self) -> PopulationSpec:
        """The static arguments of ``population_forward`` for the loaded capacities."""
        return PopulationSpec(self.num_outputs, self.depth, self.activations, self.aggregations)

    def params(self) -> PopulationParams:
        """The live parameter tensors (updated in place by ``load`` unless capacities grew)."""
        return PopulationParams(*(getattr(self, name) for name in PopulationParams._fields))

    def forward(self, obs: Tensor) -> Tensor:
        """obs [P, E, n_in] or [P * E, n_in] -> [P, E, n_out]."""
        return population_forward(obs, self.params(), self.spec)

    def _allocate(self, P: int) -> None:
        """Fresh zero buffers for the current capacities, on the buffers' device and float dtype."""
        dtype, device = self.bias.dtype, self.bias.device
        N, n_in = self.num_outputs + self.hidden, self.num_inputs
        K = self.fan_in if not self.sum_path else 0
        G = P if not self.sum_path else 0  # general-path tensors are empty on the sum path
        shapes = {
            "bias": ([P, 1, N], dtype), "input_weight": ([P, n_in, N], dtype),
            "hidden_weight": ([P, N, N] if self.sum_path else [P, 0, 0], dtype),
            "activation": ([P, 1, N], torch.long), "floor": ([P, 1, N], dtype),
            "response": ([G, 1, N], dtype), "aggregation": ([G, 1, N], torch.long),
            "hidden_index": ([G, 1, N * K], torch.long), "hidden_edge_weight": ([G, 1, N, K], dtype),
            "input_pad": ([G, 1, N, n_in], torch.bool), "edge_pad": ([G, 1, N, n_in + K], torch.bool),
        }
        for name, (shape, dt) in shapes.items():
            self.register_buffer(name, torch.zeros(shape, dtype=dt, device=device))

    def load(self, genomes: Sequence[Any]) -> bool:
        """Write genomes' parameters into the buffers in place; True if capacities grew (new tensors)."""
        act_id = {ACTIVATION_NAMES[i]: i for i in self.activations}
        agg_id = {AGGREGATION_NAMES[i]: i for i in self.aggregations}
        plan = plan_population(genomes, self.input_keys, self.output_keys, act_id, agg_id)
        P = plan.population
        hidden = _capacity(plan.hidden, self.hidden)
        fan_in = self.fan_in if self.sum_path else _capacity(plan.fan_in, self.fan_in)
        depth = _capacity(plan.depth, self.depth)
        grew = (P, hidden, fan_in, depth) != (self.population, self.hidden, self.fan_in, self.depth)
        self.population, self.hidden, self.fan_in, self.depth = P, hidden, fan_in, depth
        if grew:
            self._allocate(P)
        self._fill(plan)
        return grew

    def _fill(self, plan: _PopulationPlan) -> None:
        """Scatter the plan's values (float64, cast like the buffers) into the zeroed buffers."""
        N, n_in, K = self.num_outputs + self.hidden, self.num_inputs, self.fan_in
        at = plan.node_p * N + plan.node_slot  # flat (p, node slot) of each required node
        in_at = (plan.in_p * n_in + plan.in_col) * N + plan.in_slot  # flat (p, input, node slot)

        def put(name: str, fill: Any, index: np.ndarray, values: Any) -> None:
            buf = getattr(self, name)
            buf.fill_(fill)
            if len(index):
                if isinstance(values, np.ndarray):
                    values = torch.from_numpy(values).to(device=buf.device, dtype=buf.dtype)
                buf.view(-1)[torch.from_numpy(index).to(buf.device)] = values

        with torch.no_grad():
            put("bias", 0.0, at, plan.bias)  # [P, 1, N]
            put("activation", self.activations[0], at, plan.activation)
            self.floor.copy_(torch.where(self.activation == RELU, 0.0, float("-inf")))
            if self.sum_path:  # response folded into the weights; hidden_weight [P, N (source), N (node)]
                put("input_weight", 0.0, in_at, plan.in_w * plan.in_resp)  # [P, n_in, N]
                put("hidden_weight", 0.0, (plan.h_p * N + plan.h_src) * N + plan.h_slot,
                    plan.h_w * plan.h_resp)
                return
            put("input_weight", 0.0, in_at, plan.in_w)
            put("response", 0.0, at, plan.response)
            put("aggregation", SUM, at, plan.aggregation)
            h_node = plan.h_p * N + plan.h_slot  # flat (p, node slot) of each hidden edge's target
            h_at = h_node * K + plan.h_k  # flat (p, node slot, position)
            put("hidden_index", 0, h_at, plan.h_src)  # [P, 1, N * K]
            put("hidden_edge_weight", 0.0, h_at, plan.h_w)  # [P, 1, N, K]
            node_in = (plan.in_p * N + plan.in_slot)  # flat (p, node slot) of each input edge's target
            put("input_pad", True, node_in * n_in + plan.in_col, False)  # [P, 1, N, n_in]
            width = n_in + K
            put("edge_pad", True, np.concatenate([node_in * width + plan.in_col,
                                                  h_node * width + n_in + plan.h_k]), False)

    def extra_repr(self) -> str:
        """Capacities and path, for print(module)."""
        return f"{self.capacities}, path={'sum' if self.sum_path else 'general'}"
