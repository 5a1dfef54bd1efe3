"""The five neat-python config sections as frozen dataclasses, each validated on construction.

Fields are named exactly as the INI keys. A field without a default is a required key; a
default is neat-python 2.0.0's default for that key. Every construction (INI, ``with_overrides``,
``dataclasses.replace``) runs the same rules, and a broken rule raises ``ConfigError`` naming
the section, the key and the rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from prosky.errors import MAX_SEED, as_float, as_integer
from prosky.neat.activations import ACTIVATIONS, AGGREGATIONS
from prosky.neat.genes import BoolAttr, FloatAttr, StringAttr
from prosky.neat.stats import STAT_FUNCTIONS

CONNECTIVITY = ("unconnected", "fs_neat_nohidden", "fs_neat", "fs_neat_hidden", "full_nodirect",
                "full", "full_direct", "partial_nodirect", "partial", "partial_direct")
"""Accepted ``initial_connection`` values (``partial*`` take a fraction: ``partial 0.5``)."""
BOOL_WORDS = ("1", "on", "yes", "true", "0", "off", "no", "false")
FLOAT_ATTRS = ("bias", "response", "time_constant", "weight")
EXTENSION_KEYS = ("enabled_crossover_disable_prob",)
"""prosky's own keys, which neat-python does not know: written to an INI only off their default."""


class ConfigError(ValueError):
    """A config problem, naming the INI section, the key and the broken rule."""

    def __init__(self, section: str, key: str | None, rule: str) -> None:
        self.section, self.key, self.rule = section, key, rule
        where = f"[{section}]" + (f" {key}" if key else "")
        super().__init__(f"{where}: {rule}")


def _check(ok: bool, section: str, key: str, rule: str, value: object) -> None:
    if not ok:
        raise ConfigError(section, key, f"{rule} (got {value!r})")


#: Field annotation -> (the check of a value, the rule it states).
_TYPE_RULES = {
    "int": (lambda v: as_integer(v) is not None, "must be an integer"),
    "int | None": (lambda v: v is None or as_integer(v) is not None, "must be an integer or None"),
    "float": (lambda v: as_float(v) is not None, "must be a number"),
    "bool": (lambda v: isinstance(v, bool), "must be True or False"),
    "str": (lambda v: isinstance(v, str), "must be a string"),
    "tuple[str, ...]": (lambda v: isinstance(v, tuple) and all(isinstance(x, str) for x in v),
                        "must be a tuple of strings"),
}


def _validate_numbers(obj: object, section: str) -> None:
    """Each field's type (a value given through ``dataclasses.replace`` or the constructor is not
    parsed from INI text), and no NaN."""
    for f in fields(obj):  # type: ignore[arg-type]
        v = getattr(obj, f.name)
        ok, rule = _TYPE_RULES[f.type]
        _check(ok(v), section, f.name, rule, v)
        if isinstance(v, float):
            _check(not math.isnan(v), section, f.name, "must not be NaN", v)


@dataclass(frozen=True, kw_only=True)
class NeatConfig:
    """The [NEAT] section."""

    pop_size: int
    """Number of genomes in every generation, kept exactly."""
    fitness_criterion: str
    """max, min or mean: how the population's fitnesses are reduced for the threshold test."""
    fitness_threshold: float
    """The run ends when fitness_criterion(fitnesses) >= this (unless no_fitness_termination)."""
    reset_on_extinction: bool
    """On complete extinction, start a fresh random population instead of raising."""
    no_fitness_termination: bool = False
    """Ignore fitness_threshold; runs end only by generation count."""
    seed: int | None = None
    """Optional default seed, used when Population is built without one."""

    def __post_init__(self) -> None:
        s = "NEAT"
        _validate_numbers(self, s)
        _check(self.pop_size >= 1, s, "pop_size", "must be >= 1", self.pop_size)
        _check(self.seed is None or 0 <= self.seed <= MAX_SEED, s, "seed", "must lie in [0, 2^63 - 1]",
               self.seed)
        _check(self.fitness_criterion in ("max", "min", "mean"), s, "fitness_criterion",
               "must be one of max, min, mean", self.fitness_criterion)


@dataclass(frozen=True, kw_only=True)
class GenomeConfig:
    """The [DefaultGenome] section (neat-python's DefaultGenomeConfig)."""

    num_inputs: int
    """Number of input pins, keyed -1..-num_inputs."""
    num_outputs: int
    """Number of output nodes, keyed 0..num_outputs-1."""
    num_hidden: int
    """Hidden nodes in every initial genome."""
    feed_forward: bool
    """Keep networks acyclic (no recurrent connections)."""
    compatibility_disjoint_coefficient: float
    """Weight of each disjoint/excess gene in the genetic distance."""
    compatibility_weight_coefficient: float
    """Weight of attribute differences of matching genes in the genetic distance."""
    conn_add_prob: float
    """Probability of an add-connection mutation per child."""
    conn_delete_prob: float
    """Probability of a delete-connection mutation per child."""
    node_add_prob: float
    """Probability of an add-node (split a connection) mutation per child."""
    node_delete_prob: float
    """Probability of a delete-node mutation per child."""
    single_structural_mutation: bool = False
    """At most one structural mutation per child, chosen with the four probabilities."""
    structural_mutation_surer: str = "default"
    """true/false/default: make failing structural mutations do something (default follows single_*)."""
    initial_connection: str = "unconnected"
    """Initial topology: one of CONNECTIVITY; partial* is followed by a fraction."""
    bias_init_mean: float
    """Mean of a new bias."""
    bias_init_stdev: float
    """Standard deviation of a new bias."""
    bias_init_type: str = "gaussian"
    """gaussian/normal or uniform initial bias distribution."""
    bias_replace_rate: float
    """Probability a bias is replaced by a new random value."""
    bias_mutate_rate: float
    """Probability a bias is perturbed by gauss(0, bias_mutate_power)."""
    bias_mutate_power: float
    """Standard deviation of a bias perturbation."""
    bias_max_value: float
    """Upper clamp of a bias."""
    bias_min_value: float
    """Lower clamp of a bias."""
    response_init_mean: float
    """Mean of a new response (the multiplier of the aggregated input)."""
    response_init_stdev: float
    """Standard deviation of a new response."""
    response_init_type: str = "gaussian"
    """gaussian/normal or uniform initial response distribution."""
    response_replace_rate: float
    """Probability a response is replaced by a new random value."""
    response_mutate_rate: float
    """Probability a response is perturbed."""
    response_mutate_power: float
    """Standard deviation of a response perturbation."""
    response_max_value: float
    """Upper clamp of a response."""
    response_min_value: float
    """Lower clamp of a response."""
    activation_default: str = "random"
    """Activation of a new node, or random/none for a uniform choice among the options."""
    activation_options: tuple[str, ...]
    """Activation names nodes may take (space separated in the INI)."""
    activation_mutate_rate: float
    """Probability a node's activation is redrawn from the options."""
    aggregation_default: str = "random"
    """Aggregation of a new node, or random/none."""
    aggregation_options: tuple[str, ...]
    """Aggregation names nodes may take."""
    aggregation_mutate_rate: float
    """Probability a node's aggregation is redrawn from the options."""
    time_constant_init_mean: float = 1.0
    """Mean of a new time constant (neat-python 2.0 CTRNN attribute; unused by feed-forward nets)."""
    time_constant_init_stdev: float = 0.0
    """Standard deviation of a new time constant."""
    time_constant_init_type: str = "gaussian"
    """gaussian/normal or uniform initial time constant distribution."""
    time_constant_replace_rate: float = 0.0
    """Probability a time constant is replaced."""
    time_constant_mutate_rate: float = 0.0
    """Probability a time constant is perturbed."""
    time_constant_mutate_power: float = 0.0
    """Standard deviation of a time constant perturbation."""
    time_constant_max_value: float = 10.0
    """Upper clamp of a time constant."""
    time_constant_min_value: float = 0.01
    """Lower clamp of a time constant."""
    weight_init_mean: float
    """Mean of a new connection weight."""
    weight_init_stdev: float
    """Standard deviation of a new connection weight."""
    weight_init_type: str = "gaussian"
    """gaussian/normal or uniform initial weight distribution."""
    weight_replace_rate: float
    """Probability a weight is replaced by a new random value."""
    weight_mutate_rate: float
    """Probability a weight is perturbed by gauss(0, weight_mutate_power)."""
    weight_mutate_power: float
    """Standard deviation of a weight perturbation."""
    weight_max_value: float
    """Upper clamp of a weight."""
    weight_min_value: float
    """Lower clamp of a weight."""
    enabled_default: str
    """Enabled state of a new connection: true/false words or random/none."""
    enabled_mutate_rate: float
    """Probability a connection's enabled flag is redrawn by a fair coin."""
    enabled_rate_to_true_add: float = 0.0
    """Extra redraw probability for disabled connections."""
    enabled_rate_to_false_add: float = 0.0
    """Extra redraw probability for enabled connections."""
    enabled_crossover_disable_prob: float = 0.75
    """prosky's key, not neat-python's: where either parent's copy of a connection gene is disabled,
    the child's copy, drawn 50/50 from the parents', is then disabled with this probability. 0.75 is
    neat-python 2.0's fixed rule; 0 is neat-python 0.92's (the published code's release), which draws
    ``enabled`` like any other attribute."""

    def __post_init__(self) -> None:
        s = "DefaultGenome"
        _validate_numbers(self, s)
        _check(self.num_inputs >= 1, s, "num_inputs", "must be >= 1", self.num_inputs)
        _check(self.num_outputs >= 1, s, "num_outputs", "must be >= 1", self.num_outputs)
        _check(self.num_hidden >= 0, s, "num_hidden", "must be >= 0", self.num_hidden)
        for k in ("compatibility_disjoint_coefficient", "compatibility_weight_coefficient"):
            _check(getattr(self, k) >= 0, s, k, "must be >= 0", getattr(self, k))
        rates = [f.name for f in fields(self) if f.name.endswith(("_prob", "_rate", "_add"))]
        for k in rates:
            v = getattr(self, k)
            _check(0.0 <= v <= 1.0, s, k, "must be a probability in [0, 1]", v)
        surer = self.structural_mutation_surer.lower()
        _check(surer in BOOL_WORDS + ("default",), s, "structural_mutation_surer",
               "must be true, false or default", self.structural_mutation_surer)
        parts = self.initial_connection.split()
        _check(bool(parts) and parts[0] in CONNECTIVITY, s, "initial_connection",
               "must be one of " + ", ".join(CONNECTIVITY), self.initial_connection)
        fraction = None
        if "partial" in parts[0]:
            try:
                fraction = float(parts[1]) if len(parts) == 2 else math.nan
            except ValueError:
                fraction = math.nan
            _check(0.0 <= fraction <= 1.0, s, "initial_connection",
                   "partial connectivity needs a fraction in [0, 1], e.g. 'partial 0.5'",
                   self.initial_connection)
        else:
            _check(len(parts) == 1, s, "initial_connection", "only partial* takes a fraction",
                   self.initial_connection)
        attrs = {}
        for a in FLOAT_ATTRS:
            lo, hi = getattr(self, f"{a}_min_value"), getattr(self, f"{a}_max_value")
            _check(lo <= hi, s, f"{a}_max_value", f"must be >= {a}_min_value ({lo})", hi)
            mean, stdev = getattr(self, f"{a}_init_mean"), getattr(self, f"{a}_init_stdev")
            kind = getattr(self, f"{a}_init_type").lower()
            _check(any(w in kind for w in ("gauss", "normal", "uniform")), s, f"{a}_init_type",
                   "must be gaussian, normal or uniform", kind)
            if "gauss" in kind or "normal" in kind:  # (FloatAttr.gaussian_init)
                _check(math.isfinite(mean) or math.isfinite(stdev), s, f"{a}_init_stdev", f"must be finite "
                       f"where {a}_init_mean is infinite (the two draw NaN genes, which no bound clamps)",
                       stdev)
            else:  # uniform on [max(min, mean - 2 stdev), min(max, mean + 2 stdev)] as FloatAttr.init
                ends = (max(lo, mean - 2 * stdev), min(hi, mean + 2 * stdev))  # draws it, not clamped
                _check(all(math.isfinite(e) for e in (*ends, ends[1] - ends[0])), s, f"{a}_init_mean",
                       f"must leave a finite interval under {a}_init_type = {kind}: max({a}_min_value, "
                       f"mean - 2 stdev) to min({a}_max_value, mean + 2 stdev) is {list(ends)}, whose ends "
                       "or width are not finite, which draws NaN or infinite genes (a + (b - a) u)", mean)
            if not (math.isfinite(lo) and math.isfinite(hi)):  # within finite bounds neat-python clamps
                for k in (f"{a}_init_mean", f"{a}_init_stdev", f"{a}_mutate_power"):
                    v = getattr(self, k)
                    _check(math.isfinite(v), s, k, f"must be finite where {a}_min_value or {a}_max_value "
                           "is infinite (it would draw infinite or NaN genes)", v)
            for k in (f"{a}_init_stdev", f"{a}_mutate_power"):
                _check(getattr(self, k) >= 0, s, k, "must be >= 0", getattr(self, k))
            attrs[a] = FloatAttr(*(getattr(self, f"{a}_{n}") for n in (
                "init_mean", "init_stdev", "init_type", "replace_rate", "mutate_rate",
                "mutate_power", "min_value", "max_value")))
        for a, registry in (("activation", ACTIVATIONS), ("aggregation", AGGREGATIONS)):
            options = getattr(self, f"{a}_options")
            _check(len(options) > 0, s, f"{a}_options", "must name at least one function", options)
            for name in options:
                _check(name in registry, s, f"{a}_options",
                       "must name registered functions: " + ", ".join(registry), name)
            default = getattr(self, f"{a}_default")
            _check(default.lower() in ("random", "none") or default in options, s, f"{a}_default",
                   f"must be random, none or one of {a}_options", default)
            attrs[a] = StringAttr(default, tuple(options), getattr(self, f"{a}_mutate_rate"))
        _check(self.enabled_default.lower() in BOOL_WORDS + ("random", "none"), s,
               "enabled_default", "must be a boolean word (true/false/...) or random/none",
               self.enabled_default)
        attrs["enabled"] = BoolAttr(self.enabled_default, self.enabled_mutate_rate,
                                    self.enabled_rate_to_true_add, self.enabled_rate_to_false_add)
        derived = {
            "attrs": attrs,
            "input_key_tuple": tuple(-i - 1 for i in range(self.num_inputs)),
            "output_key_tuple": tuple(range(self.num_outputs)),
            "connection_type": parts[0],
            "connection_fraction": fraction,
            "surer": (surer in ("1", "on", "yes", "true")
                      or (surer == "default" and self.single_structural_mutation)),
        }
        for k, v in derived.items():
            object.__setattr__(self, k, v)

    @property
    def input_keys(self) -> list[int]:
        """Input pin keys [-1, ..., -num_inputs]."""
        return list(self.input_key_tuple)

    @property
    def output_keys(self) -> list[int]:
        """Output node keys [0, ..., num_outputs - 1]."""
        return list(self.output_key_tuple)


@dataclass(frozen=True, kw_only=True)
class SpeciesSetConfig:
    """The [DefaultSpeciesSet] section."""

    compatibility_threshold: float
    """A genome joins the closest species whose representative is nearer than this."""

    def __post_init__(self) -> None:
        _validate_numbers(self, "DefaultSpeciesSet")
        _check(self.compatibility_threshold > 0, "DefaultSpeciesSet", "compatibility_threshold",
               "must be > 0", self.compatibility_threshold)


@dataclass(frozen=True, kw_only=True)
class StagnationConfig:
    """The [DefaultStagnation] section."""

    species_fitness_func: str = "mean"
    """How a species' fitness is computed from its members': max, min, mean, median, median2."""
    max_stagnation: int = 15
    """Species that have not improved for this many generations are removed."""
    species_elitism: int = 0
    """The this-many fittest species are never removed for stagnation."""

    def __post_init__(self) -> None:
        s = "DefaultStagnation"
        _validate_numbers(self, s)
        _check(self.species_fitness_func in STAT_FUNCTIONS, s, "species_fitness_func",
               "must be one of " + ", ".join(STAT_FUNCTIONS), self.species_fitness_func)
        _check(self.max_stagnation >= 1, s, "max_stagnation", "must be >= 1", self.max_stagnation)
        _check(self.species_elitism >= 0, s, "species_elitism", "must be >= 0", self.species_elitism)


@dataclass(frozen=True, kw_only=True)
class ReproductionConfig:
    """The [DefaultReproduction] section."""

    elitism: int = 0
    """The this-many fittest members of each species are copied unchanged."""
    survival_threshold: float = 0.2
    """Fraction of each species (at least 2) allowed to be parents."""
    min_species_size: int = 1
    """Fewest offspring a surviving species gets (effectively max(this, elitism))."""

    def __post_init__(self) -> None:
        s = "DefaultReproduction"
        _validate_numbers(self, s)
        _check(self.elitism >= 0, s, "elitism", "must be >= 0", self.elitism)
        _check(0.0 < self.survival_threshold <= 1.0, s, "survival_threshold", "must be in (0, 1]",
               self.survival_threshold)
        _check(self.min_species_size >= 1, s, "min_species_size", "must be >= 1",
               self.min_species_size)
