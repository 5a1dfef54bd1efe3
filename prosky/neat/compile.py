"""Genomes -> torch: one genome as a scriptable per-layer module, and the shared torch activations.

``compile_genome`` builds the enabled connections as a networkx DiGraph, keeps the nodes that feed
an output, and evaluates ``networkx.topological_generations`` layer by layer; every node is
``act(bias + response * agg(w * x))`` with neat-python 2.0.0's definitions, so outputs match the
per-node reference ``prosky.neat.activate``, but for one case that random weights never meet: maxabs
over inputs of exactly equal magnitude and opposite sign gives the positive one, where the reference
(as neat-python's ``max(key=abs)``) gives the first in connection order. The module scripts and traces;
a saved TorchScript file needs only torch to load. ``compile_population`` (in ``batched_population.py``)
batches P genomes.
"""

from typing import Any

import networkx as nx
import torch
from torch import Tensor, nn

ACTIVATION_NAMES: tuple[str, ...] = (
    "sigmoid", "tanh", "sin", "gauss", "relu", "elu", "lelu", "selu", "softplus", "identity",
    "clamped", "inv", "log", "exp", "abs", "hat", "square", "cube",
)
"""Activations the torch compiler supports; a name's index is its integer id in compiled modules."""
AGGREGATION_NAMES: tuple[str, ...] = ("product", "sum", "max", "min", "maxabs", "median", "mean")
"""Aggregations the torch compiler supports; a name's index is its integer id."""
SUM = AGGREGATION_NAMES.index("sum")
RELU = ACTIVATION_NAMES.index("relu")
IDENTITY = ACTIVATION_NAMES.index("identity")


def activation(z: Tensor, kind: int) -> Tensor:
    """neat-python activation number ``kind`` (an index of ACTIVATION_NAMES), elementwise."""
    if kind == 0:  # sigmoid
        return torch.sigmoid(torch.clamp(5.0 * z, -60.0, 60.0))
    if kind == 1:  # tanh
        return torch.tanh(torch.clamp(2.5 * z, -60.0, 60.0))
    if kind == 2:  # sin
        return torch.sin(torch.clamp(5.0 * z, -60.0, 60.0))
    if kind == 3:  # gauss
        return torch.exp(-5.0 * torch.clamp(z, -3.4, 3.4) ** 2)
    if kind == 4:  # relu
        return z.masked_fill(~(z > 0.0), 0.0)
    if kind == 5:  # elu
        return torch.where(z > 0.0, z, torch.expm1(torch.clamp(z, max=0.0)))
    if kind == 6:  # lelu
        return torch.where(z > 0.0, z, 0.005 * z)
    if kind == 7:  # selu
        lam, alpha = 1.0507009873554804934193349852946, 1.6732632423543772848170429916717
        return torch.where(z > 0.0, lam * z, (lam * alpha) * torch.expm1(torch.clamp(z, max=0.0)))
    if kind == 8:  # softplus
        return 0.2 * torch.log1p(torch.exp(torch.clamp(5.0 * z, -60.0, 60.0)))
    if kind == 9:  # identity
        return z
    if kind == 10:  # clamped
        return torch.clamp(z, -1.0, 1.0)
    if kind == 11:  # inv: 1 / z, 0 where z == 0
        return torch.where(z == 0.0, torch.zeros_like(z), torch.reciprocal(z))
    if kind == 12:  # log
        return torch.log(torch.clamp(z, min=1e-7))
    if kind == 13:  # exp
        return torch.exp(torch.clamp(z, -60.0, 60.0))
    if kind == 14:  # abs
        return torch.abs(z)
    if kind == 15:  # hat
        return torch.clamp(1.0 - torch.abs(z), min=0.0)
    if kind == 16:  # square
        return z * z
    if kind == 17:  # cube
        return z * z * z
    raise ValueError("unknown activation id")


def aggregate(v: Tensor, pad: Tensor, kind: int) -> Tensor:
    """neat-python aggregation ``kind`` over the last dim of v, skipping entries where pad is True."""
    if kind == 1:  # sum
        return v.masked_fill(pad, 0.0).sum(-1)
    if kind == 0:  # product (1.0 for no inputs)
        return v.masked_fill(pad, 1.0).prod(-1)
    empty = pad.all(-1)
    if kind == 2:  # max
        r = v.masked_fill(pad, float("-inf")).amax(-1)
    elif kind == 3:  # min
        r = v.masked_fill(pad, float("inf")).amin(-1)
    elif kind == 4:  # maxabs: the signed input of largest magnitude (+ on an exact +-tie)
        hi = v.masked_fill(pad, float("-inf")).amax(-1)
        lo = v.masked_fill(pad, float("inf")).amin(-1)
        r = torch.where(hi >= -lo, hi, lo)
    elif kind == 5:  # median, averaging the middle two for even counts
        n = (~pad).sum(-1, keepdim=True)  # [..., 1]
        s = v.masked_fill(pad, float("inf")).sort(-1).values
        shape = list(s.shape)
        shape[-1] = 1
        lo_i = (torch.clamp(n - 1, min=0) // 2).expand(shape)
        hi_i = torch.clamp(n // 2, max=v.shape[-1] - 1).expand(shape)
        r = 0.5 * (s.gather(-1, lo_i) + s.gather(-1, hi_i)).squeeze(-1)
    elif kind == 6:  # mean
        n = (~pad).sum(-1).to(v.dtype)
        r = v.masked_fill(pad, 0.0).sum(-1) / torch.clamp(n, min=1.0)
    else:
        raise ValueError("unknown aggregation id")
    return r.masked_fill(empty, 0.0)  # max/min/... of no inputs is 0.0


def activate_nodes(z: Tensor, kinds: Tensor, present: list[int]) -> Tensor:
    """Per-node activation: node i gets activation kinds[i]; present lists the ids that occur."""
    out = activation(z, present[0])
    for k in present[1:]:
        out = torch.where(kinds == k, activation(z, k), out)
    return out


def aggregate_nodes(v: Tensor, pad: Tensor, kinds: Tensor, present: list[int]) -> Tensor:
    """Per-node aggregation over v's last dim; kinds has v's shape without it."""
    out = aggregate(v, pad, present[0])
    for k in present[1:]:
        out = torch.where(kinds == k, aggregate(v, pad, k), out)
    return out


def name_id(name: str, table: tuple[str, ...], what: str) -> int:
    """The id of name in table; ValueError naming an unsupported one."""
    if name not in table:
        raise ValueError(f"{what} {name!r} has no torch version (supported: {', '.join(table)})")
    return table.index(name)


def genome_config(config: Any) -> Any:
    """The genome section of a prosky Config (or neat-python's genome_config, or the section itself)."""
    for attr in ("genome", "genome_config"):
        section = getattr(config, attr, None)
        if section is not None:
            return section
    if not (hasattr(config, "input_keys") and hasattr(config, "output_keys")):
        raise TypeError(f"config: expected a prosky.neat.Config (or its genome section, or a neat-python "
                        f"Config), got {type(config).__name__}")
    return config


def required_graph(genome: Any, config: Any) -> nx.DiGraph:
    """Enabled connections as a DiGraph pruned to the nodes that feed an output (edge attr 'weight')."""
    gc = genome_config(config)
    inputs = set(gc.input_keys)
    g = nx.DiGraph()
    g.add_nodes_from(gc.output_keys)
    g.add_edges_from((a, b, {"weight": float(c.weight)}) for (a, b), c in genome.connections.items()
                     if c.enabled and b not in inputs)
    keep = set(gc.output_keys)
    for o in gc.output_keys:
        keep |= nx.ancestors(g, o)
    pruned = g.subgraph(keep).copy()
    if not nx.is_directed_acyclic_graph(pruned):
        raise ValueError("genome: the enabled connections feeding the outputs contain a cycle")
    for n in pruned:
        if n not in inputs and n not in genome.nodes:
            raise ValueError(f"genome: connection references node {n}, which has no node gene"
                             + (f" (negative keys are inputs, and the config has {len(inputs)}: a genome of "
                                "another config?)" if n < 0 else ""))
    return pruned


class GenomeLayer(nn.Module):
    """One topological generation: state [B, S] -> [B, S + M], appending its M nodes' values."""

    act_present: list[int]
    agg_present: list[int]

    def __init__(self, src: Tensor, weight: Tensor, pad: Tensor, bias: Tensor, response: Tensor,
                 act: Tensor, agg: Tensor) -> None:
        super().__init__()
        self.register_buffer("src", src)  # [M, K] long, state columns
        self.register_buffer("weight", weight)  # [M, K]
        self.register_buffer("pad", pad)  # [M, K] bool, True where no connection
        self.register_buffer("bias", bias)  # [M]
        self.register_buffer("response", response)  # [M]
        self.register_buffer("act", act)  # [M] long
        self.register_buffer("agg", agg)  # [M] long
        self.act_present = sorted(set(act.tolist()))
        self.agg_present = sorted(set(agg.tolist()))

    def forward(self, state: Tensor) -> Tensor:
        """state [B, S] -> [B, S + M]."""
        m, k = self.src.shape
        x = state.index_select(1, self.src.reshape(-1)).view(state.shape[0], m, k)  # [B, M, K]
        s = aggregate_nodes(x * self.weight, self.pad, self.agg, self.agg_present)  # [B, M]
        out = activate_nodes(self.bias + self.response * s, self.act, self.act_present)  # [B, M]
        return torch.cat([state, out], 1)


class GenomeModule(nn.Module):
    """One genome's network: obs [B, n_in] -> outputs [B, n_out] in output_keys order."""

    def __init__(self, layers: list[GenomeLayer], out_index: Tensor, num_inputs: int) -> None:
        super().__init__()
        self.layers = nn.ModuleList(layers)
        self.register_buffer("out_index", out_index)  # [n_out] long, state columns
        self.num_inputs = num_inputs

    def forward(self, x: Tensor) -> Tensor:
        """x [B, n_in] -> [B, n_out]; a ValueError for any other shape (an extra column would otherwise be
        read as a node's value)."""
        if not torch.jit.is_tracing() and (x.dim() != 2 or x.shape[1] != self.num_inputs):  # a trace fixes it
            raise ValueError("obs: expected shape [B, " + str(self.num_inputs) + "], got "
                             + str(list(x.shape)))
        state = x
        for layer in self.layers:
            state = layer(state)
        return state.index_select(1, self.out_index)


def compile_genome(genome: Any, config: Any, dtype: torch.dtype = torch.float32,
                   device: torch.device | str | None = None) -> GenomeModule:
    """A genome as a torch module mapping [B, n_in] -> [B, n_out]; scriptable, follows ``.to()``."""
    gc = genome_config(config)
    inputs = list(gc.input_keys)
    g = required_graph(genome, config)
    column = {k: i for i, k in enumerate(inputs)}  # state column of every computed value
    layers = []
    for generation in nx.topological_generations(g):
        nodes = sorted(n for n in generation if n not in column)
        if not nodes:
            continue
        preds = [list(g.predecessors(n)) for n in nodes]
        m, k = len(nodes), max(1, max(len(p) for p in preds))
        src = torch.zeros(m, k, dtype=torch.long)
        weight = torch.zeros(m, k, dtype=torch.float64)
        pad = torch.ones(m, k, dtype=torch.bool)
        for i, (n, ps) in enumerate(zip(nodes, preds, strict=True)):
            for j, a in enumerate(ps):
                src[i, j], weight[i, j], pad[i, j] = column[a], g.edges[a, n]["weight"], False
        genes = [genome.nodes[n] for n in nodes]
        layers.append(GenomeLayer(
            src, weight, pad,
            torch.tensor([float(ng.bias) for ng in genes], dtype=torch.float64),
            torch.tensor([float(ng.response) for ng in genes], dtype=torch.float64),
            torch.tensor([name_id(ng.activation, ACTIVATION_NAMES, "activation") for ng in genes]),
            torch.tensor([name_id(ng.aggregation, AGGREGATION_NAMES, "aggregation") for ng in genes]),
        ))
        for n in nodes:
            column[n] = len(column)
    out_index = torch.tensor([column[o] for o in gc.output_keys], dtype=torch.long)
    return GenomeModule(layers, out_index, len(inputs)).to(device=device, dtype=dtype)


def compile_population(genomes: Any, config: Any, **kwargs: Any) -> nn.Module:
    """All genomes as one batched module (see ``prosky.neat.batched_population.PopulationModule``)."""
    from prosky.neat.batched_population import PopulationModule

    return PopulationModule(genomes, config, **kwargs)
