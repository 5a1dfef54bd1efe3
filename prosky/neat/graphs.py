"""Directed-graph helpers with neat-python 2.0.0's semantics (``neat.graphs``), ordered outputs.

Returned layers are lists sorted by node key, so that iteration never depends on set order.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence


def creates_cycle(connections: Iterable[tuple[int, int]], test: tuple[int, int]) -> bool:
    """True if adding ``test`` to the acyclic graph ``connections`` would create a cycle."""
    i, o = test
    if i == o:
        return True
    succ: dict[int, list[int]] = {}
    for a, b in connections:
        succ.setdefault(a, []).append(b)
    visited = {o}
    stack = [o]
    while stack:
        n = stack.pop()
        for b in succ.get(n, ()):
            if b == i:
                return True
            if b not in visited:
                visited.add(b)
                stack.append(b)
    return False


def required_for_output(inputs: Sequence[int], outputs: Sequence[int],
                        connections: Iterable[tuple[int, int]]) -> set[int]:
    """Non-input nodes whose value can reach an output (outputs always included); membership only."""
    input_set = set(inputs)
    preds: dict[int, list[int]] = {}
    for a, b in connections:
        preds.setdefault(b, []).append(a)
    required = set(outputs)
    stack = list(outputs)
    while stack:
        n = stack.pop()
        for a in preds.get(n, ()):
            if a not in required and a not in input_set:
                required.add(a)
                stack.append(a)
    return required


def feed_forward_layers(inputs: Sequence[int], outputs: Sequence[int],
                        connections: Sequence[tuple[int, int]]) -> tuple[list[list[int]], set[int]]:
    """Layers of required nodes, each computable from inputs and earlier layers, and the required set.

    As neat-python: required nodes without incoming connections ("bias neurons") form the first
    layer; a node enters a layer once all its required predecessors are computed; nodes on a
    cycle (possible only in recurrent genomes) never enter a layer.
    """
    required = required_for_output(inputs, outputs, connections)
    preds: dict[int, list[int]] = {}
    for a, b in connections:
        if b in required and (a in required or a in inputs):
            preds.setdefault(b, []).append(a)
    has_input = {b for _, b in connections}
    ordered_required = sorted(required)
    ready = set(inputs)
    layers: list[list[int]] = []
    bias_neurons = [n for n in ordered_required if n not in has_input]
    if bias_neurons:
        layers.append(bias_neurons)
        ready.update(bias_neurons)
    pending = [n for n in ordered_required if n not in ready and n in preds]
    while pending:
        layer = [n for n in pending if all(a in ready for a in preds[n])]
        if not layer:
            break
        layers.append(layer)
        ready.update(layer)
        pending = [n for n in pending if n not in ready]
    return layers, required
