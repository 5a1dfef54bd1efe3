"""Activation/aggregation registries against neat-python 2.0.0's own definitions."""

import math

import pytest

from prosky.neat.activations import ACTIVATIONS, AGGREGATIONS

neat = pytest.importorskip("neat")

Z = [-100.0, -13.0, -2.5, -1.0, -0.3, -1e-9, 0.0, 1e-9, 0.2, 0.5, 1.0, 3.3, 7.0, 12.5, 100.0]
LISTS = [[], [0.0], [1.5], [-2.0, 3.0], [3.0, -2.0, 0.5], [1.0, 2.0, 3.0, 4.0], [-5.0, 5.0, -1.0, 0.25, 2.0]]


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


def test_default_sets_match_neat_python():
    assert list(ACTIVATIONS) == list(neat.activations.ActivationFunctionSet().functions)
    assert list(AGGREGATIONS) == list(neat.aggregations.AggregationFunctionSet().functions)


@pytest.mark.parametrize("name", list(ACTIVATIONS))
def test_activation_values_equal_neat_python(name):
    theirs = neat.activations.ActivationFunctionSet().get(name)
    for z in Z:
        assert _same(ACTIVATIONS[name](z), theirs(z)), (name, z)


@pytest.mark.parametrize("name", list(AGGREGATIONS))
def test_aggregation_values_equal_neat_python(name):
    theirs = neat.aggregations.AggregationFunctionSet().get(name)
    for xs in LISTS:
        assert _same(float(AGGREGATIONS[name](list(xs))), float(theirs(list(xs)))), (name, xs)


def test_scaled_sigmoid_and_tanh():
    assert ACTIVATIONS["sigmoid"](0.0) == 0.5
    assert ACTIVATIONS["sigmoid"](1.0) == pytest.approx(1 / (1 + math.exp(-5.0)))
    assert ACTIVATIONS["sigmoid"](1000.0) == pytest.approx(1 / (1 + math.exp(-60.0)))
    assert ACTIVATIONS["tanh"](0.4) == pytest.approx(math.tanh(1.0))
    assert ACTIVATIONS["inv"](0.0) == 0.0
    assert AGGREGATIONS["product"]([]) == 1.0
    assert AGGREGATIONS["maxabs"]([-3.0, 2.0]) == -3.0
    assert AGGREGATIONS["median"]([1.0, 2.0, 10.0, 20.0]) == 6.0
