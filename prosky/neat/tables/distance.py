"""Genetic distances between table rows: ``Genome.distance`` for many pairs in a few array operations."""

from __future__ import annotations

import numpy as np

from prosky.neat.sections import GenomeConfig
from prosky.neat.tables.gene_table import GeneTable

_CHUNK_CELLS = 1 << 22  # pairs x columns per block, bounding the temporaries' memory


def _term(on_a, on_b, diff, c_w: float, c_dis: float) -> np.ndarray:
    """(c_w * sum of matching-gene differences + c_dis * disjoint) / larger gene count, 0 if none."""
    both = on_a & on_b
    na, nb = on_a.sum(-1), on_b.sum(-1)
    disjoint = na + nb - 2 * both.sum(-1)
    total = np.where(both, diff, 0.0).sum(-1) * c_w + c_dis * disjoint  # absent cells never count
    size = np.maximum(na, nb)
    return np.where(size > 0, total / np.maximum(size, 1), 0.0)


def distances(t: GeneTable, rows_a: np.ndarray, rows_b: np.ndarray, config: GenomeConfig) -> np.ndarray:
    """[len(rows_a), len(rows_b)] neat-python 2.x distances: node term + connection term.

    Node genes differ by |d bias| + |d response| + |d time_constant| + [activation differs] +
    [aggregation differs]; connection genes by |d weight| + [enabled differs]; genes are matched by
    key, as ``Genome.distance``.
    """
    rows_a, rows_b = np.asarray(rows_a, np.int64), np.asarray(rows_b, np.int64)
    c_dis, c_w = config.compatibility_disjoint_coefficient, config.compatibility_weight_coefficient
    K, N = t.K, t.N
    out = np.empty((len(rows_a), len(rows_b)))
    step = max(1, _CHUNK_CELLS // max(1, len(rows_b) * (K + N)))
    b = rows_b
    bn = (t.n_on[b, :N], t.n_bias[b, :N], t.n_resp[b, :N], t.n_tc[b, :N], t.n_act[b, :N], t.n_agg[b, :N])
    bc = (t.c_on[b, :K], t.c_w[b, :K], t.c_en[b, :K])
    for s in range(0, len(rows_a), step):
        a = rows_a[s: s + step, None]
        node_diff = (np.abs(t.n_bias[a, :N] - bn[1]) + np.abs(t.n_resp[a, :N] - bn[2])
                     + np.abs(t.n_tc[a, :N] - bn[3]) + (t.n_act[a, :N] != bn[4]) + (t.n_agg[a, :N] != bn[5]))
        conn_diff = np.abs(t.c_w[a, :K] - bc[1]) + (t.c_en[a, :K] != bc[2])
        out[s: s + step] = (_term(t.n_on[a, :N], bn[0], node_diff, c_w, c_dis)
                            + _term(t.c_on[a, :K], bc[0], conn_diff, c_w, c_dis))
    return out
