"""Small statistics helpers with neat-python 2.0.0's exact semantics (``neat.math_util``)."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence


def mean(values: Iterable[float]) -> float:
    """Arithmetic mean (raises ZeroDivisionError on an empty input, as neat-python)."""
    vals = [float(v) for v in values]
    return sum(vals) / len(vals)


def median(values: Iterable[float]) -> float:
    """Upper-middle element for even lengths (neat-python's ``median``)."""
    vals = sorted(values)
    return vals[len(vals) // 2]


def median2(values: Iterable[float]) -> float:
    """Median that averages the two middle values for even lengths (neat-python's ``median2``)."""
    vals = list(values)
    n = len(vals)
    if n <= 2:
        return mean(vals)
    vals.sort()
    if n % 2 == 1:
        return vals[n // 2]
    i = n // 2
    return (vals[i - 1] + vals[i]) / 2.0


def variance(values: Iterable[float]) -> float:
    """Population variance."""
    vals = list(values)
    m = mean(vals)
    return sum((v - m) ** 2 for v in vals) / len(vals)


def stdev(values: Iterable[float]) -> float:
    """Population standard deviation."""
    return math.sqrt(variance(values))


STAT_FUNCTIONS: dict[str, Callable[[Sequence[float]], float]] = {
    "min": min,
    "max": max,
    "mean": mean,
    "median": median,
    "median2": median2,
}
"""Names accepted by ``species_fitness_func`` (neat-python's ``stat_functions``)."""
