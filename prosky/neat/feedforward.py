"""The plain-Python per-node reference evaluation of one genome (neat-python's FeedForwardNetwork).

This is the ground truth the compiled torch networks are tested against: enabled connections
only, nodes that cannot reach an output are ignored, nodes in the order of neat-python's
``feed_forward_layers``, and node value = act(bias + response * agg([w * x for each input])),
with each node's inputs in ``genome.connections`` order. An output with no inputs gives
act(bias + response * agg([])). Outputs that never become computable (only possible with
recurrent genomes) read 0.0, as in neat-python.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from prosky.neat.activations import ACTIVATIONS, AGGREGATIONS
from prosky.neat.config import Config
from prosky.neat.genome import Genome
from prosky.neat.graphs import feed_forward_layers


@dataclass(frozen=True)
class NodeEval:
    """How to compute one node: its key, functions by name, bias, response and (source, weight) links."""

    node: int
    activation: str
    aggregation: str
    bias: float
    response: float
    links: tuple[tuple[int, float], ...]


def node_evals(genome: Genome, config: Config) -> list[NodeEval]:
    """The evaluation plan of ``genome``: one NodeEval per required node, in layer order."""
    gc = config.genome
    inputs, outputs = gc.input_key_tuple, gc.output_key_tuple
    enabled = [k for k, c in genome.connections.items() if c.enabled]
    layers, required = feed_forward_layers(inputs, outputs, enabled)
    incoming: dict[int, list[tuple[int, float]]] = {}
    input_set = set(inputs)
    for key in enabled:
        i, o = key
        if o in required and (i in required or i in input_set):
            incoming.setdefault(o, []).append((i, genome.connections[key].weight))
    plan = []
    for layer in layers:
        for n in layer:
            ng = genome.nodes[n]
            plan.append(NodeEval(n, ng.activation, ng.aggregation, ng.bias, ng.response,
                                 tuple(incoming.get(n, ()))))
    return plan


def run_plan(plan: Sequence[NodeEval], config: Config, inputs: Sequence[float]) -> list[float]:
    """Evaluate a ``node_evals`` plan on one input vector (reuse a plan across many inputs)."""
    gc = config.genome
    if len(inputs) != gc.num_inputs:
        raise ValueError(f"expected {gc.num_inputs} inputs, got {len(inputs)}")
    values = dict(zip(gc.input_key_tuple, inputs, strict=True))
    for k in gc.output_key_tuple:
        values[k] = 0.0
    for ev in plan:
        s = AGGREGATIONS[ev.aggregation]([values[i] * w for i, w in ev.links])
        values[ev.node] = ACTIVATIONS[ev.activation](ev.bias + ev.response * s)
    return [values[k] for k in gc.output_key_tuple]


def activate(genome: Genome, config: Config, inputs: Sequence[float]) -> list[float]:
    """Evaluate ``genome`` on one input vector; returns the output node values in key order."""
    return run_plan(node_evals(genome, config), config, inputs)
