"""Historical markings: innovation numbers and hidden-node keys, deduplicated per generation.

As in neat-python 2.0.0 (and the NEAT paper) a global counter numbers every new connection gene,
and within one generation the same structural change gets the same number: keys are
``(in, out, kind)`` with kind 'initial_connection', 'add_connection', 'add_node_in' or
'add_node_out'. The per-generation table is cleared at the start of each reproduction.

Deliberate difference: hidden-node keys also come from this tracker, and splitting the same
connection twice in one generation (in two genomes) yields the same new node key, so both
splits are the same innovation (the NEAT paper's rule). neat-python 2.0.0 gives every split a
fresh node key, so its two new connections never match across genomes.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class InnovationTracker:
    """Global innovation counter, hidden-node counter and this generation's dedup tables."""

    global_counter: int = 0
    """Last innovation number handed out (the first one is 1)."""
    next_node_key: int = 0
    """Key the next new hidden node gets."""
    generation_innovations: dict[tuple[int, int, str], int] = field(default_factory=dict)
    """(in, out, kind) -> innovation number, for the current generation."""
    generation_splits: dict[tuple[int, int], int] = field(default_factory=dict)
    """Split connection (in, out) -> new node key, for the current generation."""

    def get_innovation_number(self, input_node: int, output_node: int,
                              mutation_type: str = "add_connection") -> int:
        """The number for this change: reused within the generation, else a new one."""
        key = (input_node, output_node, mutation_type)
        number = self.generation_innovations.get(key)
        if number is None:
            self.global_counter += 1
            number = self.global_counter
            self.generation_innovations[key] = number
        return number

    def new_node_key(self) -> int:
        """A hidden-node key never handed out before."""
        key = self.next_node_key
        self.next_node_key += 1
        return key

    def split_node_key(self, connection: tuple[int, int], taken: dict[int, object]) -> int:
        """Node key for splitting ``connection``: shared within a generation unless ``taken``."""
        key = self.generation_splits.get(connection)
        if key is None:
            key = self.new_node_key()
            self.generation_splits[connection] = key
        elif key in taken:
            key = self.new_node_key()
        return key

    def reset_generation(self) -> None:
        """Forget this generation's changes (counters are kept, so numbers never repeat)."""
        self.generation_innovations.clear()
        self.generation_splits.clear()
