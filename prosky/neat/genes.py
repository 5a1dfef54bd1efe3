"""Node and connection genes, and the attribute rules that initialise and mutate them.

The attribute rules follow neat-python 2.0.0's ``attributes.py``: a float is perturbed by
``gauss(0, mutate_power)`` with probability ``mutate_rate``, else replaced by a fresh initial
value with probability ``replace_rate``, and clamped to ``[min_value, max_value]``. Deliberate
difference: where a rule cannot change the value (all its rates are zero) no random number is
drawn; the distribution of outcomes is unchanged, only the RNG stream differs.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

_TRUE = ("1", "on", "yes", "true")
_FALSE = ("0", "off", "no", "false")
_RANDOM = ("random", "none")


@dataclass(slots=True)
class NodeGene:
    """An output or hidden node: value = activation(bias + response * aggregation(w * x))."""

    key: int
    bias: float
    response: float
    activation: str
    aggregation: str
    time_constant: float = 1.0

    def copy(self) -> NodeGene:
        """An independent copy."""
        return NodeGene(self.key, self.bias, self.response, self.activation, self.aggregation,
                        self.time_constant)

    def distance(self, other: NodeGene, weight_coefficient: float) -> float:
        """neat-python's node gene distance (time_constant included, as in 2.0.0)."""
        d = abs(self.bias - other.bias) + abs(self.response - other.response)
        d += abs(self.time_constant - other.time_constant)
        if self.activation != other.activation:
            d += 1.0
        if self.aggregation != other.aggregation:
            d += 1.0
        return d * weight_coefficient

    def crossover(self, other: NodeGene, rng: random.Random) -> NodeGene:
        """Each attribute from either parent with probability 1/2 (self when random() > 0.5)."""
        r = rng.random
        return NodeGene(
            self.key,
            self.bias if r() > 0.5 else other.bias,
            self.response if r() > 0.5 else other.response,
            self.activation if r() > 0.5 else other.activation,
            self.aggregation if r() > 0.5 else other.aggregation,
            self.time_constant if r() > 0.5 else other.time_constant,
        )


@dataclass(slots=True)
class ConnectionGene:
    """A directed connection ``key = (in, out)`` carrying its historical innovation number."""

    key: tuple[int, int]
    weight: float
    enabled: bool
    innovation: int

    def copy(self) -> ConnectionGene:
        """An independent copy."""
        return ConnectionGene(self.key, self.weight, self.enabled, self.innovation)

    def distance(self, other: ConnectionGene, weight_coefficient: float) -> float:
        """neat-python's connection gene distance: |dw| + 1 if enabled differs, times c_w."""
        d = abs(self.weight - other.weight)
        if self.enabled != other.enabled:
            d += 1.0
        return d * weight_coefficient

    def crossover(self, other: ConnectionGene, rng: random.Random,
                  disable_prob: float = 0.75) -> ConnectionGene:
        """Attributes 50/50; if either parent is disabled the child is then disabled with p =
        ``disable_prob`` (neat-python 2.0: 0.75; 0.92: 0, no extra rule)."""
        r = rng.random
        weight = self.weight if r() > 0.5 else other.weight
        enabled = self.enabled if r() > 0.5 else other.enabled
        if (not self.enabled or not other.enabled) and r() < disable_prob:
            enabled = False
        return ConnectionGene(self.key, weight, enabled, self.innovation)


@dataclass(frozen=True, slots=True)
class FloatAttr:
    """Initialisation and mutation rule of one float attribute (bias, response, weight, ...)."""

    init_mean: float
    init_stdev: float
    init_type: str
    replace_rate: float
    mutate_rate: float
    mutate_power: float
    min_value: float
    max_value: float

    def clamp(self, value: float) -> float:
        """value clamped to [min_value, max_value]."""
        return max(min(value, self.max_value), self.min_value)

    @property
    def gaussian_init(self) -> bool:
        """Whether ``init`` draws from a gaussian (else uniform)."""
        kind = self.init_type.lower()
        return "gauss" in kind or "normal" in kind

    @property
    def can_change(self) -> bool:
        """Whether ``mutate`` can change a value (else it returns it without drawing)."""
        return self.mutate_rate > 0.0 or self.replace_rate > 0.0

    def init(self, rng: random.Random) -> float:
        """A fresh value: clamped gauss(mean, stdev), or uniform on mean +- 2 stdev within bounds."""
        if self.gaussian_init:
            return self.clamp(rng.gauss(self.init_mean, self.init_stdev))
        lo = max(self.min_value, self.init_mean - 2 * self.init_stdev)
        hi = min(self.max_value, self.init_mean + 2 * self.init_stdev)
        return rng.uniform(lo, hi)

    def mutate(self, value: float, rng: random.Random) -> float:
        """Perturb with p = mutate_rate, else replace with p = replace_rate, else keep."""
        if self.mutate_rate <= 0.0 and self.replace_rate <= 0.0:  # not can_change
            return value
        r = rng.random()
        if r < self.mutate_rate:
            return self.clamp(value + rng.gauss(0.0, self.mutate_power))
        if r < self.replace_rate + self.mutate_rate:
            return self.init(rng)
        return value


@dataclass(frozen=True, slots=True)
class BoolAttr:
    """Initialisation and mutation rule of a boolean attribute (``enabled``)."""

    default: str
    mutate_rate: float
    rate_to_true_add: float
    rate_to_false_add: float

    def init(self, rng: random.Random) -> bool:
        """The configured default, or a fair coin for 'random'/'none'."""
        d = self.default.lower()
        if d in _TRUE:
            return True
        if d in _FALSE:
            return False
        return rng.random() < 0.5

    def mutate(self, value: bool, rng: random.Random) -> bool:
        """With the (direction-adjusted) rate, draw a fair coin; the value may stay the same."""
        rate = self.mutate_rate + (self.rate_to_false_add if value else self.rate_to_true_add)
        if rate > 0 and rng.random() < rate:
            return rng.random() < 0.5
        return value


@dataclass(frozen=True, slots=True)
class StringAttr:
    """Initialisation and mutation rule of a choice attribute (activation, aggregation)."""

    default: str
    options: tuple[str, ...]
    mutate_rate: float

    def init(self, rng: random.Random) -> str:
        """The default, or a uniform choice among the options for 'random'/'none'."""
        if self.default.lower() in _RANDOM:
            return rng.choice(self.options)
        return self.default

    @property
    def can_change(self) -> bool:
        """Whether ``mutate`` draws at all (it may still redraw the old value)."""
        return self.mutate_rate > 0

    def mutate(self, value: str, rng: random.Random) -> str:
        """With p = mutate_rate, a uniform choice among the options (may equal the old value)."""
        if self.mutate_rate > 0 and rng.random() < self.mutate_rate:
            return rng.choice(self.options)
        return value
