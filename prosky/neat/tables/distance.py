"""Genetic distances between table rows: ``Genome.distance`` for many pairs in a few array operations."""

from __future__ import annotations

import numpy as np

from prosky.neat.sections import GenomeConfig
from prosky.neat.tables.gene_table import GeneTable

_CHUNK_CELLS = 1 << 16  # pairs x ranks per block: temporaries of 512 KB, which stay in cache
_NODE_DIFF = (("n_bias", True), ("n_resp", True), ("n_tc", True), ("n_act", False), ("n_agg", False))
_CONN_DIFF = (("c_w", True), ("c_en", False))


class _Side:
    """The genes of ``rows_b`` of one kind ("c" or "n"), gathered once for many ``term`` calls."""

    def __init__(self, t: GeneTable, kind: str, rows_b: np.ndarray, position: np.ndarray,
                 fields: tuple[tuple[str, bool], ...]) -> None:
        self.t, self.fields, self.position = t, fields, position  # position: table row -> place in rows_b
        self.ranks, self.lens = getattr(t, f"{kind}_rank"), getattr(t, f"{kind}_len")
        self.n_ranks = t.K if kind == "c" else t.N
        self.at = np.minimum(self.ranks[rows_b], self.n_ranks)  # [B, slots]: rank, n_ranks if empty
        self.values = [getattr(t, f)[rows_b] for f, _ in fields]
        self.nb = self.lens[rows_b]
        self._every: list[np.ndarray] | None = None  # rows_b spread over every rank, once asked

    def _spread(self, at: np.ndarray, values: list[np.ndarray], cols: np.ndarray) -> list[np.ndarray]:
        """[held] + [each field] of the rows whose slots hold ranks ``at``, as [rows, len(cols)] arrays
        over the ranks ``cols`` (0 / False where a row lacks the rank)."""
        n = len(at) * len(cols)
        if len(cols) == self.n_ranks:  # every rank: its own column
            c, absent = at, at == self.n_ranks
        else:
            col_of = np.full(self.n_ranks + 1, -1)
            col_of[cols] = np.arange(len(cols))
            c = col_of[at]
            absent = c < 0
        flat = np.where(absent, n, np.arange(len(at))[:, None] * len(cols) + c).reshape(-1)  # n: dropped
        out = []
        for v in [np.ones(at.shape, bool)] + values:
            spread = np.zeros(n + 1, v.dtype)
            spread[flat] = v.reshape(-1)
            out.append(spread[:n].reshape(len(at), len(cols)))
        return out

    def term(self, rows_a: np.ndarray, c_w: float, c_dis: float) -> np.ndarray:
        """[A, B] (c_w * sum over shared genes of their difference + c_dis * disjoint genes) / larger
        gene count (0 if both have none). A gene's difference sums |a - b| over the float fields and
        [a != b] over the others.

        Both sides are spread over the ranks some row of rows_a holds (all ranks when that is most of
        them): the cost follows (rows_a x rows_b) x those ranks, as a dense table's columns would, but
        rows_b's genes of other ranks are never read.
        """
        at_a = np.minimum(self.ranks[rows_a], self.n_ranks)
        held = np.zeros(self.n_ranks + 1, bool)
        held[at_a] = True
        held = held[: self.n_ranks]
        if 2 * np.count_nonzero(held) < len(held):
            cols = np.flatnonzero(held)
            b_side = self._spread(self.at, self.values, cols)
        else:  # every rank: rows_b's spread is the same for every rows_a, so it is kept
            cols = np.arange(len(held))
            if self._every is None:
                self._every = self._spread(self.at, self.values, cols)
            b_side = self._every
        inside = self.position[rows_a]
        if b_side is self._every and (inside >= 0).all():  # rows of rows_b: already spread
            a_side = [x[inside] for x in b_side]
        else:
            a_side = self._spread(at_a, [getattr(self.t, f)[rows_a] for f, _ in self.fields], cols)
        na, nb = self.lens[rows_a][:, None], self.nb
        out = np.empty((len(rows_a), len(nb)))
        step = max(1, _CHUNK_CELLS // max(1, len(nb) * len(cols)))
        for s in range(0, len(rows_a), step):
            a = [x[s: s + step, None] for x in a_side]
            diff = None
            for (_, is_float), mine, theirs in zip(self.fields, a[1:], b_side[1:], strict=True):
                d = np.abs(mine - theirs) if is_float else (mine != theirs)
                diff = d if diff is None else diff + d
            both = a[0] & b_side[0]
            disjoint = na[s: s + step] + nb - 2 * both.sum(-1)
            total = np.where(both, diff, 0.0).sum(-1) * c_w + c_dis * disjoint  # absent cells never count
            size = np.maximum(na[s: s + step], nb)
            out[s: s + step] = np.where(size > 0, total / np.maximum(size, 1), 0.0)
        return out


class Distances:
    """Distances from any rows to the fixed ``rows_b`` (their genes gathered once): ``of(rows_a)``.
    The table must not change while it is in use."""

    def __init__(self, t: GeneTable, rows_b: np.ndarray, config: GenomeConfig) -> None:
        rows_b = np.asarray(rows_b, np.int64)
        self.n = len(rows_b)
        self.c_dis = config.compatibility_disjoint_coefficient
        self.c_w = config.compatibility_weight_coefficient
        position = np.full(t.rows, -1)  # table row -> its place in rows_b (-1: not there)
        position[rows_b] = np.arange(len(rows_b))
        self.sides = tuple(_Side(t, kind, rows_b, position, fields)
                           for kind, fields in (("n", _NODE_DIFF), ("c", _CONN_DIFF)))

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
