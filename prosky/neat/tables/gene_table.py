"""A population's genes as dense arrays: one row per genome, one column per gene key.

Connection columns are keyed by (in, out) and node columns by node key, shared by every row; a
cell holds that genome's gene for the key, or nothing (``c_on`` / ``n_on`` False). Columns are
appended as structural mutations invent keys (with spare capacity, so an append rarely copies)
and dropped once no row holds them (``take`` with ``live_columns``, or ``compact``). Activations
and aggregations are stored as indices into the config's option lists.

``from_genomes`` and ``genome`` convert to and from the object engine's ``Genome``, which stays
the reference: the table engine is tested against it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from prosky.neat.genes import ConnectionGene, NodeGene
from prosky.neat.genome import Genome
from prosky.neat.sections import GenomeConfig

CONN_FIELDS = ("c_on", "c_w", "c_en", "c_innov")
NODE_FIELDS = ("n_on", "n_bias", "n_resp", "n_act", "n_agg", "n_tc")
_DTYPES = {"c_on": bool, "c_w": np.float64, "c_en": bool, "c_innov": np.int64, "n_on": bool,
           "n_bias": np.float64, "n_resp": np.float64, "n_act": np.int16, "n_agg": np.int16,
           "n_tc": np.float64}


class GeneTable:
    """R genomes over K connection columns and N node columns (arrays sized to capacity)."""

    def __init__(self, rows: int, act_names: Sequence[str], agg_names: Sequence[str],
                 conn_cap: int = 64, node_cap: int = 64) -> None:
        self.act_names, self.agg_names = tuple(act_names), tuple(agg_names)
        self.K = self.N = 0
        self.conn_in = np.zeros(conn_cap, np.int64)
        self.conn_out = np.zeros(conn_cap, np.int64)
        self.node_key = np.zeros(node_cap, np.int64)
        self.conn_col: dict[tuple[int, int], int] = {}
        self.node_col: dict[int, int] = {}
        for f in CONN_FIELDS:
            setattr(self, f, np.zeros((rows, conn_cap), _DTYPES[f]))
        for f in NODE_FIELDS:
            setattr(self, f, np.zeros((rows, node_cap), _DTYPES[f]))

    @classmethod
    def for_config(cls, rows: int, config: GenomeConfig, conn_cap: int = 64,
                   node_cap: int = 64) -> GeneTable:
        """An empty table whose activation/aggregation indices refer to the config's options."""
        a = config.attrs
        return cls(rows, a["activation"].options, a["aggregation"].options, conn_cap, node_cap)

    @property
    def rows(self) -> int:
        """Number of genomes (rows)."""
        return self.c_on.shape[0]

    # ---- columns ---------------------------------------------------------------------------------
    def conn_column(self, key: tuple[int, int]) -> int:
        """The column of connection ``key``, appended (empty in every row) if new."""
        col = self.conn_col.get(key)
        if col is None:
            if self.K == len(self.conn_in):
                self._grow(CONN_FIELDS, ("conn_in", "conn_out"), max(64, self.K))
            col = self.K
            self.K += 1
            self.conn_in[col], self.conn_out[col] = key
            self.conn_col[key] = col
        return col

    def node_column(self, key: int) -> int:
        """The column of node ``key``, appended (empty in every row) if new."""
        col = self.node_col.get(key)
        if col is None:
            if self.N == len(self.node_key):
                self._grow(NODE_FIELDS, ("node_key",), max(64, self.N))
            col = self.N
            self.N += 1
            self.node_key[col] = key
            self.node_col[key] = col
        return col

    def _grow(self, fields: Sequence[str], keys: Sequence[str], extra: int) -> None:
        for f in fields:
            a = getattr(self, f)
            setattr(self, f, np.concatenate([a, np.zeros((a.shape[0], extra), a.dtype)], axis=1))
        for f in keys:
            a = getattr(self, f)
            setattr(self, f, np.concatenate([a, np.zeros(extra, a.dtype)]))

    def gene_counts(self) -> tuple[np.ndarray, np.ndarray]:
        """(node genes, connection genes, disabled ones included) of every row."""
        nodes = np.count_nonzero(self.n_on[:, : self.N], axis=1)
        return nodes, np.count_nonzero(self.c_on[:, : self.K], axis=1)

    def live_columns(self) -> tuple[np.ndarray, np.ndarray]:
        """(connection columns, node columns) that some row holds, in column order."""
        return np.flatnonzero(self.c_on[:, : self.K].any(0)), np.flatnonzero(self.n_on[:, : self.N].any(0))

    def compact(self, spare: int = 64) -> None:
        """Drop the columns no row holds (keeping column order), leaving ``spare`` free columns."""
        self.__dict__.update(self.take(np.arange(self.rows), *self.live_columns(), spare=spare).__dict__)

    # ---- rows ------------------------------------------------------------------------------------
    def take(self, rows: np.ndarray | Sequence[int], conn_cols: np.ndarray | None = None,
             node_cols: np.ndarray | None = None, spare: int = 64) -> GeneTable:
        """A new table of the given rows (in that order): with the same columns, or with only
        ``conn_cols`` and ``node_cols`` (in that order, each gather one pass over the new cells) and
        ``spare`` free columns after them."""
        if (conn_cols is None) != (node_cols is None):
            raise ValueError("take: pass both conn_cols and node_cols, or neither")
        rows = np.asarray(rows, np.int64)
        t = GeneTable.__new__(GeneTable)
        t.act_names, t.agg_names = self.act_names, self.agg_names
        if conn_cols is None:
            t.K, t.N = self.K, self.N
            for f in ("conn_in", "conn_out", "node_key"):
                setattr(t, f, getattr(self, f).copy())
            t.conn_col, t.node_col = dict(self.conn_col), dict(self.node_col)
            for f in CONN_FIELDS + NODE_FIELDS:
                setattr(t, f, getattr(self, f)[rows])
            return t
        t.K, t.N = len(conn_cols), len(node_cols)
        for fields, cols, keys in ((CONN_FIELDS, conn_cols, ("conn_in", "conn_out")),
                                   (NODE_FIELDS, node_cols, ("node_key",))):
            flat = (rows[:, None] * getattr(self, fields[0]).shape[1] + cols).reshape(-1)
            for f in fields:
                a = getattr(self, f)
                b = np.zeros((len(rows), len(cols) + spare), a.dtype)
                b[:, : len(cols)] = a.reshape(-1).take(flat).reshape(len(rows), len(cols))
                setattr(t, f, b)
            for f in keys:
                setattr(t, f, np.concatenate([getattr(self, f)[cols], np.zeros(spare, np.int64)]))
        pairs = zip(t.conn_in[: t.K].tolist(), t.conn_out[: t.K].tolist(), strict=True)
        t.conn_col = {key: c for c, key in enumerate(pairs)}
        t.node_col = {key: c for c, key in enumerate(t.node_key[: t.N].tolist())}
        return t

    def sizes(self, rows: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(node genes, enabled connection genes) of the first ``rows`` rows (all by default)."""
        r = self.rows if rows is None else rows
        return self.n_on[:r].sum(1), (self.c_on[:r] & self.c_en[:r]).sum(1)

    # ---- conversion ------------------------------------------------------------------------------
    @classmethod
    def from_genomes(cls, genomes: Sequence[Genome], config: GenomeConfig) -> GeneTable:
        """One row per genome, columns in order of first appearance."""
        t = cls.for_config(len(genomes), config)
        act = {n: i for i, n in enumerate(t.act_names)}
        agg = {n: i for i, n in enumerate(t.agg_names)}
        for r, g in enumerate(genomes):
            for key, ng in g.nodes.items():
                c = t.node_column(key)
                t.n_on[r, c] = True
                t.n_bias[r, c], t.n_resp[r, c], t.n_tc[r, c] = ng.bias, ng.response, ng.time_constant
                t.n_act[r, c], t.n_agg[r, c] = act[ng.activation], agg[ng.aggregation]
            for key, cg in g.connections.items():
                c = t.conn_column(key)
                t.c_on[r, c], t.c_w[r, c], t.c_en[r, c], t.c_innov[r, c] = (True, cg.weight, cg.enabled,
                                                                           cg.innovation)
        return t

    def genome(self, row: int, key: int, fitness: float | None = None) -> Genome:
        """Row ``row`` as an object-engine ``Genome`` (genes in column order)."""
        g = Genome(key)
        g.fitness = fitness
        for c in np.flatnonzero(self.n_on[row, : self.N]).tolist():
            k = int(self.node_key[c])
            g.nodes[k] = NodeGene(k, float(self.n_bias[row, c]), float(self.n_resp[row, c]),
                                  self.act_names[self.n_act[row, c]], self.agg_names[self.n_agg[row, c]],
                                  float(self.n_tc[row, c]))
        for c in np.flatnonzero(self.c_on[row, : self.K]).tolist():
            k = (int(self.conn_in[c]), int(self.conn_out[c]))
            g.connections[k] = ConnectionGene(k, float(self.c_w[row, c]), bool(self.c_en[row, c]),
                                              int(self.c_innov[row, c]))
        return g

    def has_node(self, row: int, key: int) -> bool:
        """Whether genome ``row`` has a gene for node ``key``."""
        c = self.node_col.get(key)
        return c is not None and bool(self.n_on[row, c])


class RowNodes:
    """The node keys of one row, as a container (what ``InnovationTracker.split_node_key`` asks)."""

    __slots__ = ("table", "row")

    def __init__(self, table: GeneTable, row: int) -> None:
        self.table, self.row = table, row

    def __contains__(self, key: object) -> bool:
        return isinstance(key, int) and self.table.has_node(self.row, key)
