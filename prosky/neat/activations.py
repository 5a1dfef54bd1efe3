"""Activation and aggregation registries, defined exactly as neat-python 2.0.0 defines them.

``ACTIVATIONS`` maps a name to a ``float -> float`` function and ``AGGREGATIONS`` maps a name to a
``list[float] -> float`` function. The torch compiler mirrors these names; users may register
their own functions here before loading a config that names them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import reduce
from operator import mul

from prosky.neat.stats import mean, median2


def sigmoid_activation(z: float) -> float:
    """neat-python's scaled sigmoid: 1 / (1 + exp(-5z)), with 5z clamped to [-60, 60]."""
    z = max(-60.0, min(60.0, 5.0 * z))
    return 1.0 / (1.0 + math.exp(-z))


def tanh_activation(z: float) -> float:
    """tanh(2.5z), with 2.5z clamped to [-60, 60]."""
    z = max(-60.0, min(60.0, 2.5 * z))
    return math.tanh(z)


def sin_activation(z: float) -> float:
    """sin(5z), with 5z clamped to [-60, 60]."""
    z = max(-60.0, min(60.0, 5.0 * z))
    return math.sin(z)


def gauss_activation(z: float) -> float:
    """exp(-5 z^2), with z clamped to [-3.4, 3.4]."""
    z = max(-3.4, min(3.4, z))
    return math.exp(-5.0 * z**2)


def relu_activation(z: float) -> float:
    """max(z, 0)."""
    return z if z > 0.0 else 0.0


def elu_activation(z: float) -> float:
    """z for z > 0, else exp(z) - 1."""
    return z if z > 0.0 else math.exp(z) - 1


def lelu_activation(z: float) -> float:
    """Leaky ReLU with slope 0.005."""
    leaky = 0.005
    return z if z > 0.0 else leaky * z


def selu_activation(z: float) -> float:
    """Scaled ELU with neat-python's constants."""
    lam = 1.0507009873554804934193349852946
    alpha = 1.6732632423543772848170429916717
    return lam * z if z > 0.0 else lam * alpha * (math.exp(z) - 1)


def softplus_activation(z: float) -> float:
    """0.2 * log(1 + exp(5z)), with 5z clamped to [-60, 60]."""
    z = max(-60.0, min(60.0, 5.0 * z))
    return 0.2 * math.log(1 + math.exp(z))


def identity_activation(z: float) -> float:
    """z."""
    return z


def clamped_activation(z: float) -> float:
    """z clamped to [-1, 1]."""
    return max(-1.0, min(1.0, z))


def inv_activation(z: float) -> float:
    """1 / z, and 0.0 where that raises (z == 0)."""
    try:
        z = 1.0 / z
    except ArithmeticError:
        return 0.0
    return z


def log_activation(z: float) -> float:
    """log(max(z, 1e-7))."""
    z = max(1e-7, z)
    return math.log(z)


def exp_activation(z: float) -> float:
    """exp(z), with z clamped to [-60, 60]."""
    z = max(-60.0, min(60.0, z))
    return math.exp(z)


def abs_activation(z: float) -> float:
    """|z|."""
    return abs(z)


def hat_activation(z: float) -> float:
    """max(0, 1 - |z|)."""
    return max(0.0, 1 - abs(z))


def square_activation(z: float) -> float:
    """z^2."""
    return z**2


def cube_activation(z: float) -> float:
    """z^3."""
    return z**3


def product_aggregation(x: list[float]) -> float:
    """Product of the inputs (1.0 for none)."""
    return reduce(mul, x, 1.0)


def sum_aggregation(x: list[float]) -> float:
    """Sum of the inputs (0 for none)."""
    return sum(x)


def max_aggregation(x: list[float]) -> float:
    """Largest input (0.0 for none)."""
    return max(x) if x else 0.0


def min_aggregation(x: list[float]) -> float:
    """Smallest input (0.0 for none)."""
    return min(x) if x else 0.0


def maxabs_aggregation(x: list[float]) -> float:
    """Input of largest magnitude, sign kept (0.0 for none)."""
    return max(x, key=abs) if x else 0.0


def median_aggregation(x: list[float]) -> float:
    """Median, averaging the middle two for even lengths (0.0 for none)."""
    return median2(x) if x else 0.0


def mean_aggregation(x: list[float]) -> float:
    """Mean (0.0 for none)."""
    return mean(x) if x else 0.0


# Insertion order is neat-python's registration order.
ACTIVATIONS: dict[str, Callable[[float], float]] = {
    "sigmoid": sigmoid_activation,
    "tanh": tanh_activation,
    "sin": sin_activation,
    "gauss": gauss_activation,
    "relu": relu_activation,
    "elu": elu_activation,
    "lelu": lelu_activation,
    "selu": selu_activation,
    "softplus": softplus_activation,
    "identity": identity_activation,
    "clamped": clamped_activation,
    "inv": inv_activation,
    "log": log_activation,
    "exp": exp_activation,
    "abs": abs_activation,
    "hat": hat_activation,
    "square": square_activation,
    "cube": cube_activation,
}
"""Activation name -> function, neat-python 2.0.0's default set."""

AGGREGATIONS: dict[str, Callable[[list[float]], float]] = {
    "product": product_aggregation,
    "sum": sum_aggregation,
    "max": max_aggregation,
    "min": min_aggregation,
    "maxabs": maxabs_aggregation,
    "median": median_aggregation,
    "mean": mean_aggregation,
}
"""Aggregation name -> function, neat-python 2.0.0's default set."""
