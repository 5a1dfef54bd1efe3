"""A population's genes as packed rows: one row per genome, its genes side by side.

Every gene key the table holds has a rank: connections are keyed by (in, out), nodes by node key,
and ranks are handed out in order of first appearance (``conn_rank`` / ``node_rank``; ``conn_in``,
``conn_out`` and ``node_key`` give a rank's key). A row holds its genes packed to the left in rank
order: genome r's connection genes are ``c_rank[r, :c_len[r]]`` (ascending) with ``c_w``, ``c_en``
and ``c_innov`` at the same positions, its node genes ``n_rank[r, :n_len[r]]`` with ``n_bias``,
``n_resp``, ``n_act``, ``n_agg`` and ``n_tc``; the slots after a row's genes hold ``EMPTY``. So a
table costs rows x (the largest genome's genes), however many distinct keys the population holds:
a key that one genome invented costs that genome one slot, not a column in every row.

Ranks order a row's genes exactly as columns of a dense rows x keys table would: ``compact`` (or
``take(..., compact=True)``) drops the keys no row holds and renumbers the rest in the same order,
and a key invented again later gets a new, last rank. Activations and aggregations are stored as
indices into the config's option lists.

``from_genomes`` and ``genome`` convert to and from the object engine's ``Genome``, which stays
the reference: the table engine is tested against it. Checkpoints of the dense layout that earlier
versions used are converted on load (``__setstate__``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from prosky.neat.genes import ConnectionGene, NodeGene
from prosky.neat.genome import Genome
from prosky.neat.sections import GenomeConfig

EMPTY = 1 << 40  # the rank of an empty slot: above every real rank, so a row stays sorted
CONN_FIELDS = ("c_rank", "c_w", "c_en", "c_innov")
NODE_FIELDS = ("n_rank", "n_bias", "n_resp", "n_act", "n_agg", "n_tc")
_DTYPES = {"c_rank": np.int64, "c_w": np.float64, "c_en": bool, "c_innov": np.int64,
           "n_rank": np.int64, "n_bias": np.float64, "n_resp": np.float64, "n_act": np.int16,
           "n_agg": np.int16, "n_tc": np.float64}
_MAP_CELLS = 1 << 21  # largest rows x ranks map ``RankIndex`` builds (16 MB; else: binary search)


def _empty(field: str, shape: tuple[int, ...]) -> np.ndarray:
    if field in ("c_rank", "n_rank"):
        return np.full(shape, EMPTY, np.int64)
    return np.zeros(shape, _DTYPES[field])


class GeneTable:
    """R genomes, each a packed row of connection genes and one of node genes (see the module)."""

    def __init__(self, rows: int, act_names: Sequence[str], agg_names: Sequence[str],
                 conn_cap: int = 64, node_cap: int = 64) -> None:
        """An empty table: ``conn_cap`` / ``node_cap`` slots a row (more are added when needed)."""
        self.act_names, self.agg_names = tuple(act_names), tuple(agg_names)
        self.K = self.N = 0
        self.conn_in = np.zeros(64, np.int64)
        self.conn_out = np.zeros(64, np.int64)
        self.node_key = np.zeros(64, np.int64)
        self.conn_rank: dict[tuple[int, int], int] = {}
        self.node_rank: dict[int, int] = {}
        self.c_len = np.zeros(rows, np.int64)
        self.n_len = np.zeros(rows, np.int64)
        for f in CONN_FIELDS:
            setattr(self, f, _empty(f, (rows, conn_cap)))
        for f in NODE_FIELDS:
            setattr(self, f, _empty(f, (rows, node_cap)))

    @classmethod
    def for_config(cls, rows: int, config: GenomeConfig, conn_cap: int = 64,
                   node_cap: int = 64) -> GeneTable:
        """An empty table whose activation/aggregation indices refer to the config's options."""
        a = config.attrs
        return cls(rows, a["activation"].options, a["aggregation"].options, conn_cap, node_cap)

    @property
    def rows(self) -> int:
        """Number of genomes (rows)."""
        return len(self.c_len)

    # ---- ranks -------------------------------------------------------------------------------------
    def conn_key_rank(self, key: tuple[int, int]) -> int:
        """The rank of connection ``key``, a new last one if the table has none."""
        rank = self.conn_rank.get(key)
        if rank is None:
            rank = self.K
            if rank == len(self.conn_in):
                self.conn_in, self.conn_out = (np.concatenate([a, np.zeros(max(64, len(a)), np.int64)])
                                               for a in (self.conn_in, self.conn_out))
            self.conn_in[rank], self.conn_out[rank] = key
            self.conn_rank[key] = rank
            self.K += 1
        return rank

    def node_key_rank(self, key: int) -> int:
        """The rank of node ``key``, a new last one if the table has none."""
        rank = self.node_rank.get(key)
        if rank is None:
            rank = self.N
            if rank == len(self.node_key):
                grow = np.zeros(max(64, len(self.node_key)), np.int64)
                self.node_key = np.concatenate([self.node_key, grow])
            self.node_key[rank] = key
            self.node_rank[key] = rank
            self.N += 1
        return rank

    # ---- the genes of one row ------------------------------------------------------------------------
    def conn_pos(self, row: int, rank: int) -> int:
        """The position of connection rank ``rank`` in row ``row``, or -1."""
        n = int(self.c_len[row])
        j = int(np.searchsorted(self.c_rank[row, :n], rank))
        return j if j < n and self.c_rank[row, j] == rank else -1

    def node_pos(self, row: int, rank: int) -> int:
        """The position of node rank ``rank`` in row ``row``, or -1."""
        n = int(self.n_len[row])
        j = int(np.searchsorted(self.n_rank[row, :n], rank))
        return j if j < n and self.n_rank[row, j] == rank else -1

    def insert_conn(self, row: int, rank: int) -> int:
        """A slot for connection rank ``rank`` in row ``row`` (which lacks it), in rank order; returns
        its position. The caller sets the attributes."""
        return self._insert(CONN_FIELDS, self.c_len, row, rank)

    def insert_node(self, row: int, rank: int) -> int:
        """A slot for node rank ``rank`` in row ``row`` (which lacks it); returns its position."""
        return self._insert(NODE_FIELDS, self.n_len, row, rank)

    def _insert(self, fields: Sequence[str], lens: np.ndarray, row: int, rank: int) -> int:
        n = int(lens[row])
        if n == getattr(self, fields[0]).shape[1]:
            self._widen(fields, max(16, n // 2))
        ranks = getattr(self, fields[0])
        if n and ranks[row, n - 1] > rank:  # not the last: make room
            j = int(np.searchsorted(ranks[row, :n], rank))
            for f in fields:
                a = getattr(self, f)
                a[row, j + 1: n + 1] = a[row, j:n]
        else:
            j = n
        ranks[row, j] = rank
        lens[row] = n + 1
        return j

    def remove_conn(self, row: int, j: int) -> None:
        """Drop the connection gene at position ``j`` of row ``row``."""
        self._remove(CONN_FIELDS, self.c_len, row, j)

    def remove_node(self, row: int, j: int) -> None:
        """Drop the node gene at position ``j`` of row ``row``."""
        self._remove(NODE_FIELDS, self.n_len, row, j)

    def _remove(self, fields: Sequence[str], lens: np.ndarray, row: int, j: int) -> None:
        n = int(lens[row])
        for f in fields:
            a = getattr(self, f)
            a[row, j: n - 1] = a[row, j + 1: n]
        getattr(self, fields[0])[row, n - 1] = EMPTY
        lens[row] = n - 1

    def keep_conns(self, row: int, keep: np.ndarray) -> None:
        """Keep only the connection genes of row ``row`` where ``keep`` (over its genes) is True."""
        n = int(self.c_len[row])
        m = int(np.count_nonzero(keep))
        if m == n:
            return
        for f in CONN_FIELDS:
            a = getattr(self, f)
            a[row, :m] = a[row, :n][keep]
        self.c_rank[row, m:n] = EMPTY
        self.c_len[row] = m

    def _widen(self, fields: Sequence[str], extra: int) -> None:
        for f in fields:
            a = getattr(self, f)
            setattr(self, f, np.concatenate([a, _empty(f, (a.shape[0], extra))], axis=1))

    # ---- whole table -------------------------------------------------------------------------------
    def conn_held(self) -> np.ndarray:
        """[rows, slots] bool: which connection slots hold a gene."""
        return np.arange(self.c_rank.shape[1]) < self.c_len[:, None]

    def gene_counts(self) -> tuple[np.ndarray, np.ndarray]:
        """(node genes, connection genes, disabled ones included) of every row."""
        return self.n_len.copy(), self.c_len.copy()

    def sizes(self, rows: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(node genes, enabled connection genes) of the first ``rows`` rows (all by default)."""
        r = self.rows if rows is None else rows
        return self.n_len[:r].copy(), (self.conn_held()[:r] & self.c_en[:r]).sum(1)

    def compact(self) -> None:
        """Drop the ranks no row holds, renumbering the others in the same order."""
        live = _renumber(self.c_rank, self.c_len, self.K)
        self.conn_in, self.conn_out, self.K = (self.conn_in[: self.K][live], self.conn_out[: self.K][live],
                                          int(np.count_nonzero(live)))
        live = _renumber(self.n_rank, self.n_len, self.N)
        self.node_key, self.N = self.node_key[: self.N][live], int(np.count_nonzero(live))
        self.conn_rank, self.node_rank = _rank_dicts(self.conn_in, self.conn_out, self.node_key)

    def take(self, rows: np.ndarray | Sequence[int], compact: bool = False, spare: int = 8) -> GeneTable:
        """A new table of the given rows (in that order), every rank kept, or with ``compact`` only
        those the new rows hold (renumbered in order). Each row has room for at least ``spare``
        more genes of either kind, and at least one slot (widths are kept while they fit, so that
        growth is rare)."""
        rows = np.asarray(rows, np.int64)
        t = GeneTable.__new__(GeneTable)
        t.act_names, t.agg_names = self.act_names, self.agg_names
        t.K, t.N = self.K, self.N
        t.conn_in, t.conn_out, t.node_key = self.conn_in.copy(), self.conn_out.copy(), self.node_key.copy()
        t.conn_rank, t.node_rank = dict(self.conn_rank), dict(self.node_rank)
        t.c_len, t.n_len = self.c_len[rows], self.n_len[rows]
        for fields, lens in ((CONN_FIELDS, t.c_len), (NODE_FIELDS, t.n_len)):
            need, have = max(1, int(lens.max(initial=0)) + spare), getattr(self, fields[0]).shape[1]
            width = have if need <= have <= need + 2 * spare else need + spare  # keep it, or resize
            for f in fields:
                a = getattr(self, f)
                if width == have:
                    setattr(t, f, a[rows])
                elif width < have:
                    setattr(t, f, a[rows, :width])
                else:
                    b = _empty(f, (len(rows), width))
                    b[:, :have] = a[rows]
                    setattr(t, f, b)
        if compact:
            t.compact()
        return t

    # ---- conversion ------------------------------------------------------------------------------
    @classmethod
    def from_genomes(cls, genomes: Sequence[Genome], config: GenomeConfig) -> GeneTable:
        """One row per genome; ranks in order of first appearance (each genome's nodes, then its
        connections)."""
        t = cls.for_config(len(genomes), config,
                           conn_cap=max((len(g.connections) for g in genomes), default=0) + 8,
                           node_cap=max((len(g.nodes) for g in genomes), default=0) + 8)
        act = {n: i for i, n in enumerate(t.act_names)}
        agg = {n: i for i, n in enumerate(t.agg_names)}
        for r, g in enumerate(genomes):
            nodes = sorted((t.node_key_rank(k), ng) for k, ng in g.nodes.items())
            conns = sorted((t.conn_key_rank(k), cg) for k, cg in g.connections.items())
            for j, (rank, ng) in enumerate(nodes):
                t.n_rank[r, j], t.n_bias[r, j], t.n_resp[r, j] = rank, ng.bias, ng.response
                t.n_tc[r, j], t.n_act[r, j], t.n_agg[r, j] = (ng.time_constant, act[ng.activation],
                                                              agg[ng.aggregation])
            for j, (rank, cg) in enumerate(conns):
                t.c_rank[r, j], t.c_w[r, j], t.c_en[r, j], t.c_innov[r, j] = (rank, cg.weight, cg.enabled,
                                                                             cg.innovation)
            t.n_len[r], t.c_len[r] = len(nodes), len(conns)
        return t

    def genome(self, row: int, key: int, fitness: float | None = None) -> Genome:
        """Row ``row`` as an object-engine ``Genome`` (genes in rank order)."""
        g = Genome(key)
        g.fitness = fitness
        n = int(self.n_len[row])
        acts, aggs = self.act_names, self.agg_names
        for k, bias, resp, act, agg, tc in zip(
                self.node_key[self.n_rank[row, :n]].tolist(), self.n_bias[row, :n].tolist(),
                self.n_resp[row, :n].tolist(), self.n_act[row, :n].tolist(), self.n_agg[row, :n].tolist(),
                self.n_tc[row, :n].tolist(), strict=True):
            g.nodes[k] = NodeGene(k, bias, resp, acts[act], aggs[agg], tc)
        n = int(self.c_len[row])
        ranks = self.c_rank[row, :n]
        for i, o, w, en, innovation in zip(self.conn_in[ranks].tolist(), self.conn_out[ranks].tolist(),
                                           self.c_w[row, :n].tolist(), self.c_en[row, :n].tolist(),
                                           self.c_innov[row, :n].tolist(), strict=True):
            g.connections[(i, o)] = ConnectionGene((i, o), w, en, innovation)
        return g

    def has_node(self, row: int, key: int) -> bool:
        """Whether genome ``row`` has a gene for node ``key``."""
        rank = self.node_rank.get(key)
        return rank is not None and self.node_pos(row, rank) >= 0

    def __setstate__(self, state: dict) -> None:
        """Unpickle; a table of the dense layout (one column per key, ``c_on`` / ``n_on`` marking the
        cells held) is packed into rows, ranks in column order."""
        if "c_on" in state:
            state = _packed_state(state)
        self.__dict__.update(state)


def _packed_state(dense: dict) -> dict:
    """The state of a dense-layout table (earlier versions' checkpoints) in the packed layout."""
    state = {k: dense[k] for k in ("act_names", "agg_names", "K", "N")}
    K, N = state["K"], state["N"]
    state["conn_in"], state["conn_out"] = dense["conn_in"][:K].copy(), dense["conn_out"][:K].copy()
    state["node_key"] = dense["node_key"][:N].copy()
    for fields, on, lens in ((CONN_FIELDS, dense["c_on"][:, :K], "c_len"),
                             (NODE_FIELDS, dense["n_on"][:, :N], "n_len")):
        r, c = np.nonzero(on)
        counts = np.bincount(r, minlength=on.shape[0])
        j = np.arange(len(r)) - np.repeat(np.cumsum(counts) - counts, counts)
        shape = (on.shape[0], int(counts.max(initial=0)) + 8)
        for f in fields:
            a = _empty(f, shape)
            a[r, j] = c if f in ("c_rank", "n_rank") else dense[f][r, c]
            state[f] = a
        state[lens] = counts.astype(np.int64)
    state["conn_rank"], state["node_rank"] = _rank_dicts(state["conn_in"], state["conn_out"],
                                                         state["node_key"])
    return state


def _rank_dicts(conn_in: np.ndarray, conn_out: np.ndarray, node_key: np.ndarray):
    """(connection key -> rank, node key -> rank) of registries holding exactly the live ranks."""
    pairs = zip(conn_in.tolist(), conn_out.tolist(), strict=True)
    return {key: c for c, key in enumerate(pairs)}, {key: c for c, key in enumerate(node_key.tolist())}


def _renumber(ranks: np.ndarray, lens: np.ndarray, n: int) -> np.ndarray:
    """Renumber the held ``ranks`` (of ``n``) in place, keeping their order, over only the ranks some row
    holds; returns which old ranks those were."""
    held = np.arange(ranks.shape[1]) < lens[:, None]
    live = np.zeros(n, bool)
    live[ranks[held]] = True
    ranks[held] = (np.cumsum(live) - 1)[ranks[held]]
    return live


class RankIndex:
    """Where given rows of a table hold given ranks: built once for ``rows``, asked many times.

    ``cells(slot, ranks)``: the flat index (``row * slots + position``, into any of the kind's
    arrays) of rank ``ranks[i]`` in row ``rows[slot[i]]``, -1 where that row lacks it or the rank is
    ``EMPTY`` (so the slots of a packed block may be asked as they are). A [rows, ranks + 1] map when it
    is small enough (``_MAP_CELLS``), else a binary search over the rows' genes, flattened (each row is
    sorted, so all of them are once offset).
    """

    def __init__(self, ranks: np.ndarray, lens: np.ndarray, n_ranks: int, rows: np.ndarray) -> None:
        rows = np.asarray(rows, np.int64)
        self.n_ranks, self.width = n_ranks, ranks.shape[1]
        block = ranks[rows]
        if len(rows) * (n_ranks + 1) <= _MAP_CELLS:
            self.map: np.ndarray | None = np.full((len(rows), n_ranks + 1), -1, np.int64)
            r, j = np.nonzero(np.arange(self.width) < lens[rows, None])
            self.map[r, block[r, j]] = rows[r] * self.width + j
        else:
            self.map, self.rows = None, rows
            self.flat = (np.arange(len(rows))[:, None] * (EMPTY + 1) + block).reshape(-1)

    def cells(self, slot: np.ndarray, ranks: np.ndarray) -> np.ndarray:
        """Flat cell indices (shaped like the broadcast of ``slot`` and ``ranks``), -1 where absent."""
        if self.map is not None:
            return self.map.reshape(-1)[slot * (self.n_ranks + 1) + np.minimum(ranks, self.n_ranks)]
        q = slot * (EMPTY + 1) + ranks
        if not len(self.flat):
            return np.full(q.shape, -1, np.int64)
        i = np.minimum(np.searchsorted(self.flat, q), len(self.flat) - 1)
        hit = (self.flat[i] == q) & (ranks < self.n_ranks)
        return np.where(hit, self.rows[slot] * self.width + i % self.width, -1)


def conn_index(t: GeneTable, rows: np.ndarray) -> RankIndex:
    """A ``RankIndex`` of the connection genes of ``t``'s ``rows``."""
    return RankIndex(t.c_rank, t.c_len, t.K, rows)


def node_index(t: GeneTable, rows: np.ndarray) -> RankIndex:
    """A ``RankIndex`` of the node genes of ``t``'s ``rows``."""
    return RankIndex(t.n_rank, t.n_len, t.N, rows)


class RowNodes:
    """The node keys of one row, as a container (what ``InnovationTracker.split_node_key`` asks)."""

    __slots__ = ("table", "row")

    def __init__(self, table: GeneTable, row: int) -> None:
        self.table, self.row = table, row

    def __contains__(self, key: object) -> bool:
        return isinstance(key, int) and self.table.has_node(self.row, key)
