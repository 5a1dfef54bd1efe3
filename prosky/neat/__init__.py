"""NEAT on plain Python objects, neat-python 2.0.0 compatible, with an ask/tell interface."""

from prosky.neat.activations import ACTIVATIONS, AGGREGATIONS
from prosky.neat.config import PUBLISHED_INI, Config
from prosky.neat.feedforward import activate, node_evals, run_plan
from prosky.neat.genes import ConnectionGene, NodeGene
from prosky.neat.genome import Genome
from prosky.neat.population import CompleteExtinctionException, Population
from prosky.neat.reporting import Reporter, StatisticsReporter, StdOutReporter
from prosky.neat.sections import (
    ConfigError,
    GenomeConfig,
    NeatConfig,
    ReproductionConfig,
    SpeciesSetConfig,
    StagnationConfig,
)
from prosky.neat.species import Species, SpeciesSet

__all__ = [
    "ACTIVATIONS",
    "AGGREGATIONS",
    "PUBLISHED_INI",
    "CompleteExtinctionException",
    "Config",
    "ConfigError",
    "ConnectionGene",
    "Genome",
    "GenomeConfig",
    "NeatConfig",
    "NodeGene",
    "Population",
    "Reporter",
    "ReproductionConfig",
    "Species",
    "SpeciesSet",
    "SpeciesSetConfig",
    "StagnationConfig",
    "StatisticsReporter",
    "StdOutReporter",
    "activate",
    "compile_genome",
    "compile_population",
    "node_evals",
    "run_plan",
]


def __getattr__(name: str):
    """compile_genome / compile_population load torch lazily, so the engine itself stays torch-free."""
    if name in ("compile_genome", "compile_population"):
        from prosky.neat import compile as _compile

        return getattr(_compile, name)
    raise AttributeError(f"module 'prosky.neat' has no attribute {name!r}")
