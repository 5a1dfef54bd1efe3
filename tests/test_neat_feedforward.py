"""The per-node reference ``activate`` against hand-computed values and neat-python's network."""

import math
import random
from pathlib import Path

import pytest

from prosky.neat import ACTIVATIONS, AGGREGATIONS, Config, ConnectionGene, Genome, NodeGene, activate
from prosky.neat.genome import configure_new
from prosky.neat.graphs import creates_cycle, feed_forward_layers, required_for_output
from prosky.neat.innovation import InnovationTracker
from prosky.neat.mutation import mutate

XOR = Path(__file__).parent / "data" / "xor.ini"


def sig(z):
    return ACTIVATIONS["sigmoid"](z)


def test_hand_computed_network():
    cfg = Config.from_ini(XOR).with_overrides({"DefaultGenome": {"num_outputs": 2}})
    g = Genome(1)
    g.nodes = {0: NodeGene(0, 0.1, 1.0, "sigmoid", "sum"), 1: NodeGene(1, -0.7, 2.0, "sigmoid", "sum"),
               5: NodeGene(5, 0.2, 0.5, "sigmoid", "sum"), 6: NodeGene(6, 0.3, 1.0, "sigmoid", "sum"),
               7: NodeGene(7, 0.0, 1.0, "sigmoid", "sum")}
    g.connections = {
        (-1, 5): ConnectionGene((-1, 5), 1.5, True, 1),
        (-2, 5): ConnectionGene((-2, 5), -2.0, True, 2),
        (5, 0): ConnectionGene((5, 0), 0.8, True, 3),
        (-1, 0): ConnectionGene((-1, 0), 9.0, False, 4),  # disabled: ignored
        (-2, 6): ConnectionGene((-2, 6), 1.0, True, 5),  # 6 reaches no output: ignored
        (7, 0): ConnectionGene((7, 0), -1.0, True, 6),  # 7 has no inputs: act(bias) "bias neuron"
    }
    x = (0.3, 0.9)
    h5 = sig(0.2 + 0.5 * (0.3 * 1.5 + 0.9 * -2.0))
    h7 = sig(0.0)
    out0 = sig(0.1 + 1.0 * (h5 * 0.8 + h7 * -1.0))
    out1 = sig(-0.7 + 2.0 * 0.0)  # output without inputs: act(bias + response * sum([]))
    assert activate(g, cfg, x) == pytest.approx([out0, out1], abs=0)
    with pytest.raises(ValueError):
        activate(g, cfg, [1.0])


def test_graph_helpers():
    conns = [(-1, 2), (2, 3), (3, 0), (-2, 3), (-1, 4), (5, 0)]
    assert creates_cycle(conns, (3, 2)) and creates_cycle(conns, (0, 0)) and not creates_cycle(conns, (2, 0))
    assert required_for_output([-1, -2], [0], conns) == {0, 2, 3, 5}
    layers, required = feed_forward_layers([-1, -2], [0], conns)
    assert layers == [[5], [2], [3], [0]] and required == {0, 2, 3, 5}


def _to_neat(genome, neat):
    ng = neat.DefaultGenome(genome.key)
    for k, n in genome.nodes.items():
        x = neat.genes.DefaultNodeGene(k)
        x.bias, x.response, x.activation, x.aggregation = n.bias, n.response, n.activation, n.aggregation
        ng.nodes[k] = x
    for k, c in genome.connections.items():
        x = neat.genes.DefaultConnectionGene(k, innovation=c.innovation)
        x.weight, x.enabled = c.weight, c.enabled
        ng.connections[k] = x
    return ng


def test_matches_neat_python_feed_forward_network(tmp_path):
    neat = pytest.importorskip("neat")
    text = XOR.read_text()
    text = text.replace("activation_options      = sigmoid", "activation_options = " + " ".join(ACTIVATIONS))
    text = text.replace("activation_mutate_rate  = 0.0", "activation_mutate_rate = 0.5")
    text = text.replace("aggregation_options     = sum", "aggregation_options = " + " ".join(AGGREGATIONS))
    text = text.replace("aggregation_mutate_rate = 0.0", "aggregation_mutate_rate = 0.5")
    text = text.replace("num_inputs              = 2", "num_inputs = 3")
    text = text.replace("num_outputs             = 1", "num_outputs = 2")
    text = text.replace("response_mutate_rate    = 0.0", "response_mutate_rate = 0.5")
    text = text.replace("response_mutate_power   = 0.0", "response_mutate_power = 0.5")
    text = text.replace("node_add_prob           = 0.2", "node_add_prob = 0.6")
    path = tmp_path / "all.ini"
    path.write_text(text)
    cfg = Config.from_ini(path)
    theirs = neat.Config(neat.DefaultGenome, neat.DefaultReproduction, neat.DefaultSpeciesSet,
                         neat.DefaultStagnation, str(path))
    rng = random.Random(0)
    tracker = InnovationTracker(next_node_key=cfg.genome.num_outputs)
    checked = 0
    for seed in range(120):
        g = Genome(seed)
        configure_new(g, cfg.genome, tracker, rng)
        for _ in range(seed % 25):
            mutate(g, cfg.genome, tracker, rng)
        net = neat.nn.FeedForwardNetwork.create(_to_neat(g, neat), theirs)
        for _ in range(5):
            x = [rng.uniform(-2, 2) for _ in range(3)]
            ours, ref = activate(g, cfg, x), net.activate(x)
            for a, b in zip(ours, ref, strict=True):
                assert (math.isnan(a) and math.isnan(b)) or a == b, (seed, x, ours, ref)
            checked += 1
    assert checked == 600
