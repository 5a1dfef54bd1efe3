"""Genetic distances between table rows: ``Genome.distance`` for many pairs in a few array operations."""

from __future__ import annotations

import numpy as np

from prosky.neat.sections import GenomeConfig
from prosky.neat.tables.gene_table import GeneTable

_CHUNK_CELLS = 1 << 22  # pairs x slots per block, bounding the temporaries' memory
_NODE_DIFF = (("n_bias", True), ("n_resp", True), ("n_tc", True), ("n_act", False), ("n_agg", False))
_CONN_DIFF = (("c_w", True), ("c_en", False))


class _Side:
    """The genes of ``rows_b`` of one kind ("c" or "n"), gathered once for many ``term`` calls."""

    def __init__(self, t: GeneTable, kind: str, rows_b: np.ndarray,
                 fields: tuple[tuple[str, bool], ...]) -> None:
        self.t, self.fields = t, fields
        self.ranks, self.lens = getattr(t, f"{kind}_rank"), getattr(t, f"{kind}_len")
        self.n_ranks = t.K if kind == "c" else t.N
        self.at = np.minimum(self.ranks[rows_b], self.n_ranks)  # [B, slots]: rank, n_ranks if empty
        self.values = [getattr(t, f)[rows_b] for f, _ in fields]
        self.nb = self.lens[rows_b]

    def term(self, rows_a: np.ndarray, c_w: float, c_dis: float) -> np.ndarray:
        """[A, B] (c_w * sum over shared genes of their difference + c_dis * disjoint genes) / larger
        gene count (0 if both have none). A gene's difference sums |a - b| over the float fields and
        [a != b] over the others.

        A block of rows_a is spread over every rank ([a, ranks + 1] arrays, the last rank standing for
        an empty slot), then read at the ranks of rows_b's slots: the cost follows rows_a x rows_b x
        slots a row, not rows_b x the ranks the table holds.
        """
        t, ranks, n_ranks, at, nb = self.t, self.ranks, self.n_ranks, self.at, self.nb
        na = self.lens[rows_a][:, None]
        out = np.empty((len(rows_a), len(nb)))
        step = max(1, _CHUNK_CELLS // max(1, at.size))
        for s in range(0, len(rows_a), step):
            a = rows_a[s: s + step]
            r, j = np.nonzero(np.arange(ranks.shape[1]) < self.lens[a][:, None])
            spread_at = (r, ranks[a][r, j])
            on = np.zeros((len(a), n_ranks + 1), bool)
            on[spread_at] = True
            both = np.take(on, at, axis=1)  # [a, B, slots]
            diff = None
            for (f, is_float), b in zip(self.fields, self.values, strict=True):
                spread = np.zeros((len(a), n_ranks + 1), b.dtype)
                spread[spread_at] = getattr(t, f)[a][r, j]
                mine = np.take(spread, at, axis=1)
                d = np.abs(mine - b) if is_float else (mine != b)
                diff = d if diff is None else diff + d
            shared = both.sum(-1)
            total = np.where(both, diff, 0.0).sum(-1) * c_w + c_dis * (na[s: s + step] + nb - 2 * shared)
            size = np.maximum(na[s: s + step], nb)
            out[s: s + step] = np.where(size > 0, total / np.maximum(size, 1), 0.0)
        return out


class Distances:
    """Distances from any rows to the fixed ``rows_b`` (their genes gathered once): ``of(rows_a)``."""

    def __init__(self, t: GeneTable, rows_b: np.ndarray, config: GenomeConfig) -> None:
        rows_b = np.asarray(rows_b, np.int64)
        self.n = len(rows_b)
        self.c_dis = config.compatibility_disjoint_coefficient
        self.c_w = config.compatibility_weight_coefficient
        self.sides = (_Side(t, "n", rows_b, _NODE_DIFF), _Side(t, "c", rows_b, _CONN_DIFF))

    def of(self, rows_a: np.ndarray | list[int]) -> np.ndarray:
        """[len(rows_a), len(rows_b)] neat-python 2.x distances: node term + connection term."""
        rows_a = np.asarray(rows_a, np.int64)
        if not len(rows_a) or not self.n:
            return np.empty((len(rows_a), self.n))
        nodes, conns = (side.term(rows_a, self.c_w, self.c_dis) for side in self.sides)
        return nodes + conns


def distances(t: GeneTable, rows_a: np.ndarray, rows_b: np.ndarray, config: GenomeConfig) -> np.ndarray:
    """[len(rows_a), len(rows_b)] neat-python 2.x distances: node term + connection term.

    Node genes differ by |d bias| + |d response| + |d time_constant| + [activation differs] +
    [aggregation differs]; connection genes by |d weight| + [enabled differs]; genes are matched by
    key, as ``Genome.distance``. Pass the few genomes (species representatives) as ``rows_a``: each
    slot of ``rows_b`` is looked up in them. (``Distances`` keeps rows_b's genes for more calls.)
    """
    return Distances(t, rows_b, config).of(rows_a)
