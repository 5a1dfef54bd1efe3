"""Crossover and mutation on gene tables, with the object engine's rules (prosky.neat.genome/mutation).

Crossover and the per-gene attribute mutations are a few numpy operations over all children at
once; structural mutations (add/delete node, add/delete connection) change one row at a time in
Python, since each is rare and touches a handful of genes. The randomness is a
``numpy.random.Generator``: the outcomes have the object engine's distributions, not its stream.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from prosky.neat.genes import BoolAttr, FloatAttr, StringAttr
from prosky.neat.graphs import creates_cycle
from prosky.neat.innovation import InnovationTracker
from prosky.neat.sections import GenomeConfig
from prosky.neat.tables.gene_table import (
    CONN_FIELDS,
    NODE_FIELDS,
    GeneTable,
    RowNodes,
    conn_index,
    node_index,
)

FLOAT_NODE_ATTRS = (("bias", "n_bias"), ("response", "n_resp"), ("time_constant", "n_tc"))
CHOICE_NODE_ATTRS = (("activation", "n_act"), ("aggregation", "n_agg"))


# ---- attribute rules, vectorised ---------------------------------------------------------------------
def float_init(rule: FloatAttr, rng: np.random.Generator, size: int | tuple[int, ...] | None = None):
    """``FloatAttr.init``: clamped gauss(mean, stdev), or uniform on mean +- 2 stdev within bounds
    (a float when ``size`` is None, else an array)."""
    if size is None and rule.gaussian_init:
        return min(max(float(rng.normal(rule.init_mean, rule.init_stdev)), rule.min_value), rule.max_value)
    if rule.gaussian_init:
        return np.clip(rng.normal(rule.init_mean, rule.init_stdev, size), rule.min_value, rule.max_value)
    lo = max(rule.min_value, rule.init_mean - 2 * rule.init_stdev)
    hi = min(rule.max_value, rule.init_mean + 2 * rule.init_stdev)
    return rng.uniform(lo, hi, size)


def bool_init(rule: BoolAttr, rng: np.random.Generator) -> bool:
    """``BoolAttr.init``: the configured default, or a fair coin."""
    d = rule.default.lower()
    if d in ("1", "on", "yes", "true"):
        return True
    if d in ("0", "off", "no", "false"):
        return False
    return bool(rng.random() < 0.5)


def choice_init(rule: StringAttr, rng: np.random.Generator) -> int:
    """``StringAttr.init`` as an option index."""
    if rule.default.lower() in ("random", "none"):
        return int(rng.integers(len(rule.options)))
    return rule.options.index(rule.default)


def mutate_float(values: np.ndarray, rule: FloatAttr, rng: np.random.Generator) -> np.ndarray:
    """``FloatAttr.mutate`` on every cell: perturb (clamped), else replace, else keep. Draws one uniform
    per cell, then normals only for the cells perturbed or replaced."""
    if not rule.can_change:
        return values
    r = rng.random(values.shape)
    out = values.copy()
    perturb = np.flatnonzero(r < rule.mutate_rate)
    out.flat[perturb] = np.clip(out.flat[perturb] + rng.normal(0.0, rule.mutate_power, len(perturb)),
                                rule.min_value, rule.max_value)
    if rule.replace_rate > 0:
        replace = np.flatnonzero((r >= rule.mutate_rate) & (r < rule.replace_rate + rule.mutate_rate))
        out.flat[replace] = float_init(rule, rng, len(replace))
    return out


def mutate_bool(values: np.ndarray, rule: BoolAttr, rng: np.random.Generator) -> np.ndarray:
    """``BoolAttr.mutate`` on every cell: with the direction-adjusted rate, a fair coin."""
    to_false = rule.mutate_rate + rule.rate_to_false_add
    to_true = rule.mutate_rate + rule.rate_to_true_add
    if to_false <= 0 and to_true <= 0:
        return values
    redraw = np.flatnonzero(rng.random(values.shape) < np.where(values, to_false, to_true))
    out = values.copy()
    out.flat[redraw] = rng.random(len(redraw)) < 0.5
    return out


def mutate_choice(values: np.ndarray, rule: StringAttr, rng: np.random.Generator) -> np.ndarray:
    """``StringAttr.mutate`` on every cell: with p = mutate_rate, a uniform option (index)."""
    if not rule.can_change:
        return values
    redraw = np.flatnonzero(rng.random(values.shape) < rule.mutate_rate)
    out = values.copy()
    out.flat[redraw] = rng.integers(len(rule.options), size=len(redraw))
    return out


def _rows(t: GeneTable, rows: slice | np.ndarray) -> slice | np.ndarray:
    """``rows`` as a slice with step 1 (a view of whole rows) or as absolute row indices."""
    if isinstance(rows, slice):
        start, stop, step = rows.indices(t.rows)
        return slice(start, stop) if step == 1 else np.arange(start, stop, step)
    return np.asarray(rows, np.int64)


def _flat(t: GeneTable, field: str, rows: slice | np.ndarray) -> np.ndarray:
    """``field`` over the slots of ``rows``, flat in row-major order: for a slice, a view of its whole
    rows (of a C-contiguous array); for row indices, a copy."""
    return getattr(t, field)[rows].reshape(-1)


def _held(lens: np.ndarray, width: int, rows: slice | np.ndarray) -> np.ndarray:
    """The flat indices (into ``_flat``'s block) of the slots of ``rows`` that hold a gene, in row-major
    order: each row's genes in rank order."""
    return np.flatnonzero(np.arange(width) < lens[rows][:, None])


def _update_cells(t: GeneTable, field: str, rows: slice | np.ndarray, cells: np.ndarray,
                  change: Callable[[np.ndarray], np.ndarray]) -> None:
    """Replace the values of ``field`` at ``cells`` (flat indices into ``_flat``'s block) by
    ``change(values)``: in place for a slice of rows of a C-contiguous array, else through one copy of
    the block."""
    arr = getattr(t, field)
    block = arr[rows]
    flat = block.reshape(-1)
    flat[cells] = change(flat[cells])
    if not isinstance(rows, slice) or not np.may_share_memory(flat, arr):  # a copy: write it back
        arr[rows] = flat.reshape(block.shape)


# ---- crossover ---------------------------------------------------------------------------------------
def crossover(t: GeneTable, rows: slice | np.ndarray, other: GeneTable, rng: np.random.Generator,
              other_rows: np.ndarray | None = None, disable_prob: float = 0.75) -> None:
    """Cross rows ``rows`` of ``t`` (the fitter parents' copies; a slice or row indices) with rows
    ``other_rows`` of ``other`` (aligned with them; by default ``other``'s first rows), in place.

    ``configure_crossover``'s rules: a child has exactly the fitter parent's genes. Connection
    genes with the same key and innovation in both parents take each attribute from either with
    p = 1/2, and end disabled with p = ``disable_prob`` (the config's
    ``enabled_crossover_disable_prob``, neat-python 2.0's 0.75 by default) if either parent's copy
    is disabled; node genes both parents have mix attributes 50/50. ``other`` must rank keys as
    ``t`` does (both made by ``take`` of one table, or ``t`` by ``take`` of ``other``, before new
    keys); the same genome as both parents gives a copy. Only the genes both parents hold are read
    and drawn for.
    """
    rows = _rows(t, rows)
    n = len(range(t.rows)[rows]) if isinstance(rows, slice) else len(rows)
    theirs = np.arange(n) if other_rows is None else np.asarray(other_rows, np.int64)
    if len(theirs) != n:
        raise ValueError(f"crossover: {n} rows against {len(theirs)} other_rows")
    distinct, slot = np.unique(theirs, return_inverse=True)
    cells, at = _matches(t, rows, other, distinct, slot, "c")
    u = rng.random((3, len(cells)))
    their_w, their_en = other.c_w.reshape(-1)[at], other.c_en.reshape(-1)[at]
    _update_cells(t, "c_w", rows, cells, lambda w: np.where(u[0] <= 0.5, their_w, w))

    def cross_enabled(en: np.ndarray) -> np.ndarray:
        pick = np.where(u[1] > 0.5, en, their_en) & (u[2] >= disable_prob)
        return np.where(en & their_en, en, pick)

    _update_cells(t, "c_en", rows, cells, cross_enabled)
    cells, at = _matches(t, rows, other, distinct, slot, "n")
    un = rng.random((5, len(cells)))
    for i, f in enumerate(("n_bias", "n_resp", "n_act", "n_agg", "n_tc")):
        mixed, take = getattr(other, f).reshape(-1)[at], un[i] <= 0.5
        _update_cells(t, f, rows, cells, lambda mine, k=take, o=mixed: np.where(k, o, mine))


def _matches(t: GeneTable, rows: slice | np.ndarray, other: GeneTable, distinct: np.ndarray,
             slot: np.ndarray, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """(flat cells of ``rows``' block, the other parent's flat cell) of the genes both parents hold, in
    row-major order; ``kind`` "c" (connections, which must also have the same innovation) or "n"
    (nodes). The other parent of row i is ``distinct[slot[i]]``."""
    block = getattr(t, f"{kind}_rank")[rows]  # [rows, slots], EMPTY past each row's genes
    index = conn_index(other, distinct) if kind == "c" else node_index(other, distinct)
    at = index.cells(slot[:, None], block)
    ok = at >= 0
    if kind == "c":  # (a missing gene's -1 reads the last cell; ``ok`` is False there anyway)
        ok &= other.c_innov.reshape(-1)[at] == t.c_innov[rows]
    cells = np.flatnonzero(ok)
    return cells, at.reshape(-1)[cells]


# ---- attribute mutation of whole rows ------------------------------------------------------------------
def mutate_attributes(t: GeneTable, rows: slice | np.ndarray, config: GenomeConfig,
                      rng: np.random.Generator) -> None:
    """Every gene of rows ``rows``: weight and enabled, then the node attributes (only slots that hold a
    gene are drawn for, in row-major order)."""
    a = config.attrs
    rows = _rows(t, rows)
    held = _held(t.c_len, t.c_rank.shape[1], rows)
    _update_cells(t, "c_w", rows, held, lambda v: mutate_float(v, a["weight"], rng))
    _update_cells(t, "c_en", rows, held, lambda v: mutate_bool(v, a["enabled"], rng))
    held = _held(t.n_len, t.n_rank.shape[1], rows)
    for attrs, mutate in ((FLOAT_NODE_ATTRS, mutate_float), (CHOICE_NODE_ATTRS, mutate_choice)):
        for name, field in attrs:
            _update_cells(t, field, rows, held, lambda v, m=mutate, r=a[name]: m(v, r, rng))


# ---- structural mutations, one row at a time ------------------------------------------------------------
def _row_conns(t: GeneTable, row: int) -> np.ndarray:
    """The connection ranks of ``row``, in order."""
    return t.c_rank[row, : t.c_len[row]]


def _row_nodes(t: GeneTable, row: int) -> list[int]:
    """The node keys of ``row``, in rank order."""
    return t.node_key[t.n_rank[row, : t.n_len[row]]].tolist()


def _new_node(t: GeneTable, row: int, key: int, config: GenomeConfig, rng: np.random.Generator) -> int:
    """Give ``row`` (which lacks it) a freshly initialised gene for node ``key``; returns its position."""
    j = t.insert_node(row, t.node_key_rank(key))
    a = config.attrs
    for name, field in FLOAT_NODE_ATTRS:
        getattr(t, field)[row, j] = float_init(a[name], rng)
    for name, field in CHOICE_NODE_ATTRS:
        getattr(t, field)[row, j] = choice_init(a[name], rng)
    return j


def _set_connection(t: GeneTable, row: int, key: tuple[int, int], weight: float, enabled: bool,
                    innovation: int) -> None:
    known = key in t.conn_rank  # a new key is in no row yet
    rank = t.conn_key_rank(key)
    j = t.conn_pos(row, rank) if known else -1
    if j < 0:
        j = t.insert_conn(row, rank)
    t.c_w[row, j], t.c_en[row, j], t.c_innov[row, j] = weight, enabled, innovation


def _outputs(config: GenomeConfig) -> frozenset[int]:
    return frozenset(config.output_key_tuple)


def _creates_cycle(t: GeneTable, row: int, key: tuple[int, int], config: GenomeConfig) -> bool:
    """``creates_cycle(row's connections, key)``, without walking the input edges.

    A cycle needs a path target -> ... -> source. Inputs (the negative keys) have no incoming
    connections (every connection NEAT makes ends at a node gene), so no path reaches or crosses an
    input: the walk needs only the connections whose source is a node gene.
    """
    i, o = key
    if i == o:
        return True
    if i < 0:  # an input (keys -1..-n): nothing reaches it
        return False
    ranks = _row_conns(t, row)
    ranks = ranks[t.conn_in[ranks] >= 0]  # connections leaving a node gene
    return creates_cycle(zip(t.conn_in[ranks].tolist(), t.conn_out[ranks].tolist(), strict=True), key)


#: The bias a node that splits a connection starts with (neat-python 2.0's rule: 0, so the split
#: changes the network as little as possible); None keeps the bias drawn for it (neat-python 0.92).
SPLIT_NODE_BIAS: float | None = 0.0


def add_node(t: GeneTable, row: int, config: GenomeConfig, tracker: InnovationTracker,
             rng: np.random.Generator) -> int | None:
    """``mutate_add_node``: split a random connection (enabled or not); the new node starts at bias
    ``SPLIT_NODE_BIAS``."""
    n = int(t.c_len[row])
    if not n:
        if config.surer:
            add_connection(t, row, config, tracker, rng)
        return None
    j = int(rng.integers(n))
    rank = t.c_rank[row, j]
    i, o, w = int(t.conn_in[rank]), int(t.conn_out[rank]), float(t.c_w[row, j])
    key = tracker.split_node_key((i, o), RowNodes(t, row))
    node = _new_node(t, row, key, config, rng)
    if SPLIT_NODE_BIAS is not None:
        t.n_bias[row, node] = SPLIT_NODE_BIAS
    t.c_en[row, j] = False
    _set_connection(t, row, (i, key), 1.0, True, tracker.get_innovation_number(i, key, "add_node_in"))
    _set_connection(t, row, (key, o), w, True, tracker.get_innovation_number(key, o, "add_node_out"))
    return key


def draw_source(nodes: list[int], config: GenomeConfig, rng: np.random.Generator) -> int:
    """add-connection's source, in one uniform draw: an input or a hidden node of the row's ``nodes``
    (neat-python 2.0's rule; 0.92 drew among every node gene and the inputs)."""
    outputs = _outputs(config)
    n_in = len(config.input_key_tuple)
    hidden = [k for k in nodes if k not in outputs]
    j = int(rng.integers(n_in + len(hidden)))
    return config.input_key_tuple[j] if j < n_in else hidden[j - n_in]


def add_connection(t: GeneTable, row: int, config: GenomeConfig, tracker: InnovationTracker,
                   rng: np.random.Generator) -> tuple[int, int] | None:
    """``mutate_add_connection``: one random (source, target) try, rejected as the object engine does."""
    nodes = _row_nodes(t, row)
    if not nodes:
        return None
    out_node = nodes[int(rng.integers(len(nodes)))]
    in_node = draw_source(nodes, config, rng)
    outputs = _outputs(config)
    key = (in_node, out_node)
    rank = t.conn_rank.get(key)
    pos = -1 if rank is None else t.conn_pos(row, rank)
    if pos >= 0:
        if config.surer:
            t.c_en[row, pos] = True
        return None
    if in_node in outputs and out_node in outputs:
        return None
    if config.feed_forward and _creates_cycle(t, row, key, config):
        return None
    a = config.attrs
    number = tracker.get_innovation_number(in_node, out_node, "add_connection")
    _set_connection(t, row, key, float(float_init(a["weight"], rng)), bool_init(a["enabled"], rng), number)
    return key


def delete_node(t: GeneTable, row: int, config: GenomeConfig, rng: np.random.Generator) -> int | None:
    """``mutate_delete_node``: a random hidden node and every connection touching it."""
    outputs = _outputs(config)
    hidden = [k for k in _row_nodes(t, row) if k not in outputs]
    if not hidden:
        return None
    key = hidden[int(rng.integers(len(hidden)))]
    ranks = _row_conns(t, row)
    t.keep_conns(row, (t.conn_in[ranks] != key) & (t.conn_out[ranks] != key))
    t.remove_node(row, t.node_pos(row, t.node_rank[key]))
    return key


def delete_connection(t: GeneTable, row: int, rng: np.random.Generator) -> tuple[int, int] | None:
    """``mutate_delete_connection``: a random connection gene, enabled or not."""
    n = int(t.c_len[row])
    if not n:
        return None
    j = int(rng.integers(n))
    rank = t.c_rank[row, j]
    t.remove_conn(row, j)
    return int(t.conn_in[rank]), int(t.conn_out[rank])


def mutate_structure(t: GeneTable, rows: Sequence[int], config: GenomeConfig, tracker: InnovationTracker,
                     rng: np.random.Generator) -> None:
    """The structural step of ``mutate`` for rows ``rows``: each kind with its own probability, or
    exactly one by ``single_structural_mutation``, in the object engine's order."""
    R = len(rows)
    probs = (config.node_add_prob, config.node_delete_prob, config.conn_add_prob, config.conn_delete_prob)
    if config.single_structural_mutation:
        div = max(1.0, sum(probs))
        edges = np.cumsum(probs) / div
        kind = np.searchsorted(edges, rng.random(R), side="right")  # 4: none
        todo = [(r, [int(kind[r])]) for r in np.flatnonzero(kind < 4).tolist()]
    else:
        hit = rng.random((R, 4)) < np.array(probs)
        todo = [(r, np.flatnonzero(hit[r]).tolist()) for r in np.flatnonzero(hit.any(1)).tolist()]
    for i, kinds in todo:
        r = rows[i]
        for k in kinds:
            if k == 0:
                add_node(t, r, config, tracker, rng)
            elif k == 1:
                delete_node(t, r, config, rng)
            elif k == 2:
                add_connection(t, r, config, tracker, rng)
            else:
                delete_connection(t, r, rng)


__all__ = ["CONN_FIELDS", "NODE_FIELDS", "add_connection", "add_node", "crossover", "delete_connection",
           "delete_node", "mutate_attributes", "mutate_structure"]
