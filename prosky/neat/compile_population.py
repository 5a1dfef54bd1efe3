"""P genomes as one batched torch forward over fixed, padded capacities that can be reloaded in place.

Layout: every genome gets N = num_outputs + hidden capacity node slots (outputs first, in
output_keys order, then its required hidden nodes). All nodes are recomputed together
``depth`` times from the inputs: after pass d every node whose longest path from the inputs has
d nodes is exact, so ``depth`` >= the deepest genome gives the reference values (extra passes
reproduce the same fixed point). Sum-only configs (the fast path) fold the response into the
weights and take one ``baddbmm`` per pass on dense [P, N, N] weights; other aggregations gather
each node's incoming values ([P, E, N, n_in + fan_in]) and reduce with masks.

``population_forward(obs, params, spec)`` is the pure function (torch.compile fullgraph-safe,
dynamic=False); ``PopulationModule`` owns the tensors, and ``load(genomes)`` rewrites them in place
while the capacities suffice (capacities double when exceeded, and only then do shapes change).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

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


def _activate(z: Tensor, p: PopulationParams, spec: PopulationSpec) -> Tensor:
    """Per-node activation of z [P, E, N]."""
    if set(spec.activations) <= {IDENTITY, RELU}:
        return torch.maximum(z, p.floor) if RELU in spec.activations else z
    return activate_nodes(z, p.activation, list(spec.activations))


def population_forward(obs: Tensor, params: PopulationParams, spec: PopulationSpec) -> Tensor:
    """obs [P, E, n_in] or [P * E, n_in] (genome-major) -> outputs [P, E, n_out]; pure."""
    P = params.bias.shape[0]
    x = obs.reshape(P, -1, obs.shape[-1])  # [P, E, n_in]
    if spec.aggregations == (SUM,):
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
        plans = [plan_genome(g, self.input_keys, self.output_keys) for g in genomes]
        P = len(genomes)
        hidden = _capacity(max((len(p.hidden) for p in plans), default=0), self.hidden)
        fan_in = self.fan_in
        if not self.sum_path:
            fan_in = _capacity(max((p.fan_in for p in plans), default=0), self.fan_in)
        depth = _capacity(max((p.depth for p in plans), default=1), self.depth)
        grew = (P, hidden, fan_in, depth) != (self.population, self.hidden, self.fan_in, self.depth)
        self.population, self.hidden, self.fan_in, self.depth = P, hidden, fan_in, depth
        if grew:
            self._allocate(P)
        self._fill(genomes, plans)
        return grew

    def _fill(self, genomes: Sequence[Any], plans: list[_Plan]) -> None:
        """Build the CPU float64 tensors of ``genomes`` and copy them into the buffers."""
        P, N, n_in, K = self.population, self.num_outputs + self.hidden, self.num_inputs, self.fan_in
        col = {k: i for i, k in enumerate(self.input_keys)}
        act_id = {ACTIVATION_NAMES[i]: i for i in self.activations}
        agg_id = {AGGREGATION_NAMES[i]: i for i in self.aggregations}
        bias, resp = [0.0] * (P * N), [0.0] * (P * N)
        act, agg = [self.activations[0]] * (P * N), [SUM] * (P * N)
        in_at: list[int] = []  # flat index (p, input column, node slot) of each input edge
        in_w: list[float] = []
        h_at: list[int] = []  # flat index (p, node slot, position) of each hidden edge
        h_src: list[int] = []
        h_w: list[float] = []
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
            b = self.bias
            dev = b.device

            def put(name: str, fill: float, at: list[int], values: Any, dtype: torch.dtype) -> None:
                buf = getattr(self, name)
                buf.fill_(fill)
                if at:
                    buf.view(-1)[torch.tensor(at, dtype=long, device=dev)] = torch.tensor(
                        values, dtype=dtype, device=dev).to(buf.dtype)

            b.copy_(torch.tensor(bias, dtype=f64).view(P, 1, N))
            act_t = torch.tensor(act, dtype=long).view(P, 1, N)
            self.activation.copy_(act_t)
            self.floor.copy_(torch.where(act_t == RELU, 0.0, float("-inf")))
            put("input_weight", 0.0, in_at, in_w, f64)  # [P, n_in, N]
            if fold:  # dense [P, N (source), N (node)]: flat (p * N + src) * N + node
                flat = [(at - at % N + s) * N + at % N for at, s in zip(h_at, h_src, strict=True)]
                put("hidden_weight", 0.0, flat, h_w, f64)
                return
            self.response.copy_(torch.tensor(resp, dtype=f64).view(P, 1, N))
            self.aggregation.copy_(torch.tensor(agg, dtype=long).view(P, 1, N))
            put("hidden_index", 0, h_at, h_src, long)  # [P, 1, N * K]
            put("hidden_edge_weight", 0.0, h_at, h_w, f64)  # [P, 1, N, K]
            in_pad = [(i // (n_in * N) * N + i % N) * n_in + i // N % n_in for i in in_at]  # (p, node, input)
            put("input_pad", True, in_pad, [False] * len(in_pad), torch.bool)  # [P, 1, N, n_in]
            width = n_in + K
            edge_pad = [i // n_in * width + i % n_in for i in in_pad]
            edge_pad += [i // K * width + n_in + i % K for i in h_at]
            put("edge_pad", True, edge_pad, [False] * len(edge_pad), torch.bool)  # [P, 1, N, n_in + K]

    def extra_repr(self) -> str:
        """Capacities and path, for print(module)."""
        return f"{self.capacities}, path={'sum' if self.sum_path else 'general'}"
