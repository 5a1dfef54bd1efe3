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
from prosky.neat.population_plan import _capacity, _PopulationPlan, plan_genome, plan_population

__all__ = ["PopulationModule", "PopulationParams", "PopulationSpec", "population_forward", "plan_genome",
           "plan_population"]


class PopulationParams(NamedTuple):
    """The tensors of a loaded population (P genomes, N node slots, K hidden fan-in slots)."""

    bias: Tensor  # [P, 1, N]
    input_weight: Tensor  # [P, n_in, N]; sum path: response * w
    hidden_weight: Tensor  # [P, S, N] (source, node slot); S = hidden slots (spec.hidden_sources) else N;
    # sum path only, else [P, 0, 0]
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
    hidden_sources: bool = False
    """Sum path: only hidden nodes feed other nodes (as NEAT's mutations make them: an output is never
    a connection's source), so the hidden passes read the hidden slots alone and the outputs are
    computed once, at the end."""


def _activate(z: Tensor, p: PopulationParams, spec: PopulationSpec, nodes: int | slice | None = None
              ) -> Tensor:
    """Per-node activation of z [P, E, N] (or of node slots ``nodes``: the first ``nodes`` if an int)."""
    floor, kind = p.floor, p.activation
    if nodes is not None:
        at = slice(0, nodes) if isinstance(nodes, int) else nodes
        floor, kind = floor[..., at], kind[..., at]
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
    if spec.hidden_sources:  # hidden slots settle among themselves, then the outputs read them once
        if spec.depth == 1:
            return _activate(c[..., :n], params, spec, n)
        hid = slice(n, None)
        w = params.hidden_weight[:, None]  # [P, 1, H (source), N (node)]
        ch = c[..., hid]
        h = _activate(ch, params, spec, hid)  # [P, E, H]
        for _ in range(spec.depth - 2):
            h = _activate(ch + (h[..., :, None] * w[..., hid]).sum(-2), params, spec, hid)
        return _activate(c[..., :n] + (h[..., :, None] * w[..., :n]).sum(-2), params, spec, n)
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
        if spec.hidden_sources:
            n = spec.num_outputs
            if spec.depth == 1:
                return _activate(c[..., :n], params, spec, n)
            hid, w = slice(n, None), params.hidden_weight  # [P, H, N]
            h = _activate(c[..., hid], params, spec, hid)
            for _ in range(spec.depth - 2):
                h = _activate(torch.baddbmm(c[..., hid], h, w[..., hid]), params, spec, hid)
            return _activate(torch.baddbmm(c[..., :n], h, w[..., :n]), params, spec, n)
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


class PopulationModule(nn.Module):
    """P genomes as one module: obs [P, E, n_in] or [P * E, n_in] -> outputs [P, E, n_out]."""

    def __init__(self, genomes: Sequence[Any], config: Any, *, min_hidden: int = 8, min_fan_in: int = 4,
                 min_depth: int = 2, dtype: torch.dtype = torch.float32,
                 device: torch.device | str | None = None, population: int | None = None) -> None:
        super().__init__()
        if not isinstance(dtype, torch.dtype) or not dtype.is_floating_point:
            raise ValueError(f"dtype: must be a floating-point dtype (the networks' weights and outputs), "
                             f"got {dtype!r}")
        gc = genome_config(config)
        self.input_keys, self.output_keys = list(gc.input_keys), list(gc.output_keys)
        self.num_inputs, self.num_outputs = len(self.input_keys), len(self.output_keys)
        self.activations = tuple(sorted({name_id(a, ACTIVATION_NAMES, "activation")
                                         for a in gc.activation_options}))
        self.aggregations = tuple(sorted({name_id(a, AGGREGATION_NAMES, "aggregation")
                                          for a in gc.aggregation_options}))
        self.sum_path = self.aggregations == (SUM,)
        counts = (min_hidden, min_fan_in, min_depth)
        if any(not isinstance(v, int) or isinstance(v, bool) for v in counts) or min_hidden < 0 or \
                min_fan_in < 1 or min_depth < 1:
            raise ValueError(f"min_hidden must be an integer >= 0, min_fan_in and min_depth integers >= 1, "
                             f"got {min_hidden!r}, {min_fan_in!r}, {min_depth!r}")
        self.minimum = {"hidden": min_hidden, "fan_in": min_fan_in, "depth": min_depth}
        self.population, self.hidden, self.depth = 0, min_hidden, min_depth
        self.fan_in = 0 if self.sum_path else min_fan_in
        self.output_sources = False  # sum path: some genome feeds a node from an output slot
        self._dtype, self._device = dtype, torch.device(device) if device is not None else torch.device("cpu")
        for name in PopulationParams._fields:
            self.register_buffer(name, torch.zeros(0, dtype=dtype, device=self._device))
        self.load(genomes, population)

    @property
    def capacities(self) -> dict[str, int]:
        """Current padded sizes: population P, node slots N, hidden slots, hidden fan-in K, depth."""
        return {"population": self.population, "nodes": self.num_outputs + self.hidden,
                "hidden": self.hidden, "fan_in": self.fan_in, "depth": self.depth}

    @property
    def spec(self) -> PopulationSpec:
        """The static arguments of ``population_forward`` for the loaded capacities."""
        return PopulationSpec(self.num_outputs, self.depth, self.activations, self.aggregations,
                              self.sum_path and not self.output_sources)

    def params(self) -> PopulationParams:
        """The live parameter tensors (updated in place by ``load`` unless capacities grew)."""
        return PopulationParams(*(getattr(self, name) for name in PopulationParams._fields))

    def forward(self, obs: Tensor) -> Tensor:
        """obs [P, E, n_in] or [P * E, n_in] (genome-major) -> [P, E, n_out]; a ValueError for any other
        shape or another float dtype than the module's."""
        P, n_in = self.population, self.num_inputs
        if P == 0:  # (an [N, n_in] batch would fail on a reshape inside)
            raise ValueError("obs: the module holds no genomes to run it through (load some first)")
        shaped = obs.dim() == 3 and obs.shape[0] == P or obs.dim() == 2 and obs.shape[0] % max(P, 1) == 0
        if not shaped or obs.shape[-1] != n_in or obs.shape[0] == 0:
            raise ValueError(f"obs: expected shape [{P}, E, {n_in}] or [{P} * E, {n_in}] (genome-major, "
                             f"E >= 1), got {list(obs.shape)}")
        if obs.dtype != self.bias.dtype:
            raise ValueError(f"obs: expected {self.bias.dtype} like the module's tensors, got {obs.dtype}")
        return population_forward(obs, self.params(), self.spec)

    def _allocate(self, P: int) -> None:
        """Fresh zero buffers for the current capacities, on the buffers' device and float dtype."""
        dtype, device = self.bias.dtype, self.bias.device
        N, n_in = self.num_outputs + self.hidden, self.num_inputs
        K = self.fan_in if not self.sum_path else 0
        S = N if self.output_sources else self.hidden  # hidden_weight's source rows
        G = P if not self.sum_path else 0  # general-path tensors are empty on the sum path
        shapes = {
            "bias": ([P, 1, N], dtype), "input_weight": ([P, n_in, N], dtype),
            "hidden_weight": ([P, S, N] if self.sum_path else [P, 0, 0], dtype),
            "activation": ([P, 1, N], torch.long), "floor": ([P, 1, N], dtype),
            "response": ([G, 1, N], dtype), "aggregation": ([G, 1, N], torch.long),
            "hidden_index": ([G, 1, N * K], torch.long), "hidden_edge_weight": ([G, 1, N, K], dtype),
            "input_pad": ([G, 1, N, n_in], torch.bool), "edge_pad": ([G, 1, N, n_in + K], torch.bool),
        }
        for name, (shape, dt) in shapes.items():
            self.register_buffer(name, torch.zeros(shape, dtype=dt, device=device))

    def load(self, genomes: Sequence[Any], population: int | None = None) -> bool:
        """Write genomes' parameters into the buffers in place; True if capacities grew (new tensors).

        ``population`` (default: as many as ``genomes``) rows are loaded: the rows past the genomes hold
        copies of the last genome (equal blocks for a blocked evaluation, without planning the copies).
        """
        n = len(genomes)
        P = n if population is None else population
        if not isinstance(P, (int, np.integer)) or isinstance(P, bool) or P < n or (P and not n):
            raise ValueError(f"population: must be an integer >= the {n} genomes (and no copies of none), "
                             f"got {population!r}")
        P = int(P)
        act_id = {ACTIVATION_NAMES[i]: i for i in self.activations}
        agg_id = {AGGREGATION_NAMES[i]: i for i in self.aggregations}
        plan = plan_population(genomes, self.input_keys, self.output_keys, act_id, agg_id)
        hidden = _capacity(plan.hidden, self.hidden)
        fan_in = self.fan_in if self.sum_path else _capacity(plan.fan_in, self.fan_in)
        depth = _capacity(plan.depth, self.depth)
        # once some genome fed a node from an output, keep the full [N, N] source layout (no flip-flop)
        out_src = self.output_sources or (self.sum_path and bool((plan.h_src < self.num_outputs).any()))
        grew = self._resize(P, hidden, fan_in, depth, out_src)
        self._fill(plan)
        with torch.no_grad():
            last = plan.population - 1
            for name in PopulationParams._fields:  # rows past the genomes: copies of the last one
                buf = getattr(self, name)
                if buf.shape[0] > plan.population:
                    buf[plan.population :] = buf[last : last + 1]
        return grew

    def _resize(self, P: int, hidden: int, fan_in: int, depth: int, output_sources: bool) -> bool:
        """Take these capacities; True (and fresh zero buffers) if any differs from the current ones."""
        grew = (P, hidden, fan_in, depth, output_sources) != (self.population, self.hidden, self.fan_in,
                                                               self.depth, self.output_sources)
        self.population, self.hidden, self.fan_in, self.depth = P, hidden, fan_in, depth
        self.output_sources = output_sources
        if grew:
            self._allocate(P)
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
            if self.sum_path:  # response folded into the weights; hidden_weight [P, S (source), N (node)]
                put("input_weight", 0.0, in_at, plan.in_w * plan.in_resp)  # [P, n_in, N]
                S, first = (N, 0) if self.output_sources else (self.hidden, self.num_outputs)
                put("hidden_weight", 0.0, (plan.h_p * S + plan.h_src - first) * N + plan.h_slot,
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
