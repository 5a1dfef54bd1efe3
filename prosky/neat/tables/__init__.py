"""The table engine: a NEAT population as packed gene rows, bred with numpy (see ``population``)."""

from prosky.neat.tables.distance import distances
from prosky.neat.tables.gene_table import GeneTable
from prosky.neat.tables.population import GenomeRows, RowsStack, TablePopulation

__all__ = ["GeneTable", "GenomeRows", "RowsStack", "TablePopulation", "distances"]
