"""Genetic distances between table rows: ``Genome.distance`` for many pairs in a few array operations."""

from __future__ import annotations

import numpy as np

from prosky.neat.sections import GenomeConfig
from prosky.neat.tables.gene_table import GeneTable

_CHUNK_CELLS = 1 << 22  # pairs x columns per block, bounding the temporaries' memory


def _columns(held: np.ndarray) -> slice | np.ndarray:
    """The columns to read: those ``held`` marks, or all of them (a cheaper slice) when most are."""
    return np.flatnonzero(held) if 2 * np.count_nonzero(held) < len(held) else slice(0, len(held))


def _term(on_a, on_b, diff, na, nb, c_w: float, c_dis: float) -> np.ndarray:
    """(c_w * sum of matching-gene differences + c_dis * disjoint) / larger gene count, 0 if none.

    ``na`` [A, 1] and ``nb`` [B] count all of each genome's genes; the cells given may be any columns
    that hold every gene the pairs share."""
    both = on_a & on_b
    disjoint = na + nb - 2 * both.sum(-1)
    total = np.where(both, diff, 0.0).sum(-1) * c_w + c_dis * disjoint  # absent cells never count
    size = np.maximum(na, nb)
    return np.where(size > 0, total / np.maximum(size, 1), 0.0)


def distances(t: GeneTable, rows_a: np.ndarray, rows_b: np.ndarray, config: GenomeConfig,
              sizes: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """[len(rows_a), len(rows_b)] neat-python 2.x distances: node term + connection term.

    Node genes differ by |d bias| + |d response| + |d time_constant| + [activation differs] +
    [aggregation differs]; connection genes by |d weight| + [enabled differs]; genes are matched by
    key, as ``Genome.distance``. Only the columns some genome of ``rows_a`` holds are read for
    ``rows_b`` (a shared gene lies in one of them), so pass the few genomes (species
    representatives) as ``rows_a``: the cost follows their genes, not the table's width. ``sizes``:
    ``t.gene_counts()``, when the caller computes distances on the same table many times.
    """
    rows_a, rows_b = np.asarray(rows_a, np.int64), np.asarray(rows_b, np.int64)
    c_dis, c_w = config.compatibility_disjoint_coefficient, config.compatibility_weight_coefficient
    out = np.empty((len(rows_a), len(rows_b)))
    if not len(rows_a) or not len(rows_b):
        return out
    cc = _columns(t.c_on[rows_a, : t.K].any(0))
    nc = _columns(t.n_on[rows_a, : t.N].any(0))
    n_nodes, n_conns = t.gene_counts() if sizes is None else sizes  # every gene counts towards a size

    def cells(rows: np.ndarray, fields: tuple[str, ...], cols: slice | np.ndarray) -> list[np.ndarray]:
        block = (rows, cols) if isinstance(cols, slice) else np.ix_(rows, cols)
        return [getattr(t, f)[block] for f in fields]

    node_f, conn_f = ("n_on", "n_bias", "n_resp", "n_tc", "n_act", "n_agg"), ("c_on", "c_w", "c_en")
    an, ac = cells(rows_a, node_f, nc), cells(rows_a, conn_f, cc)
    bn, bc = cells(rows_b, node_f, nc), cells(rows_b, conn_f, cc)
    nb_n, nb_c = n_nodes[rows_b], n_conns[rows_b]
    step = max(1, _CHUNK_CELLS // max(1, len(rows_b) * (bn[0].shape[1] + bc[0].shape[1])))
    for s in range(0, len(rows_a), step):
        a = slice(s, s + step)
        na_n, na_c = n_nodes[rows_a[a], None], n_conns[rows_a[a], None]
        A = [x[a, None] for x in an]
        node_diff = (np.abs(A[1] - bn[1]) + np.abs(A[2] - bn[2]) + np.abs(A[3] - bn[3])
                     + (A[4] != bn[4]) + (A[5] != bn[5]))
        C = [x[a, None] for x in ac]
        conn_diff = np.abs(C[1] - bc[1]) + (C[2] != bc[2])
        out[a] = (_term(A[0], bn[0], node_diff, na_n, nb_n, c_w, c_dis)
                  + _term(C[0], bc[0], conn_diff, na_c, nb_c, c_w, c_dis))
    return out
