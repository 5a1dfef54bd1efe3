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
from prosky.neat.tables.gene_table import CONN_FIELDS, NODE_FIELDS, GeneTable, RowNodes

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


def _flat(t: GeneTable, field: str, rows: slice | np.ndarray, width: int) -> np.ndarray:
    """``field`` over a block of cells, flat in row-major order: for a slice, a view of its whole rows
    (every column, spare ones included); for row indices, a copy of the first ``width`` columns."""
    arr = getattr(t, field)
    return arr[rows].reshape(-1) if isinstance(rows, slice) else arr[rows, :width].reshape(-1)


def _cells(t: GeneTable, field: str, rows: slice | np.ndarray, width: int, cells: np.ndarray) -> np.ndarray:
    """The values of ``field`` at ``cells``: flat indices into the block of ``_flat``."""
    return _flat(t, field, rows, width)[cells]


def _update_cells(t: GeneTable, field: str, rows: slice | np.ndarray, width: int, cells: np.ndarray,
                  change: Callable[[np.ndarray], np.ndarray]) -> None:
    """Replace the values of ``field`` at ``cells`` (as in ``_cells``) by ``change(values)``: in place
    for a slice of rows (of a C-contiguous array), else through one copy of the block."""
    arr = getattr(t, field)
    flat = _flat(t, field, rows, width)
    flat[cells] = change(flat[cells])
    if not isinstance(rows, slice):
        arr[rows, :width] = flat.reshape(len(rows), width)
    elif not np.may_share_memory(flat, arr):  # the whole-row block was not a view: write it back
        arr[rows] = flat.reshape(arr[rows].shape)


# ---- crossover ---------------------------------------------------------------------------------------
def crossover(t: GeneTable, rows: slice | np.ndarray, other: GeneTable, rng: np.random.Generator) -> None:
    """Cross rows ``rows`` of ``t`` (the fitter parents' copies; a slice or row indices) with
    ``other``'s rows (aligned with them), in place.

    ``configure_crossover``'s rules: a child has exactly the fitter parent's genes. Connection
    genes with the same key and innovation in both parents take each attribute from either with
    p = 1/2, and end disabled with p = 0.75 if either parent's copy is disabled; node genes both
    parents have mix attributes 50/50. ``other`` must have ``t``'s columns (both made by ``take``
    of one table); the same genome as both parents gives a copy. Only the genes both parents hold are
    read and drawn for.
    """
    rows = _rows(t, rows)
    same_width = (t.c_on.shape[1], t.n_on.shape[1]) == (other.c_on.shape[1], other.n_on.shape[1])
    if isinstance(rows, slice) and same_width:  # whole rows on both sides: views, updated in place
        every, K, N = slice(0, other.rows), t.c_on.shape[1], t.n_on.shape[1]
    else:
        rows = np.arange(t.rows)[rows]
        every, K, N = np.arange(other.rows), t.K, t.N
    same_innovation = _flat(t, "c_innov", rows, K) == _flat(other, "c_innov", every, K)
    both = _flat(t, "c_on", rows, K) & _flat(other, "c_on", every, K)
    match = np.flatnonzero(both & same_innovation)  # flat cells of the rows x K block
    u = rng.random((3, len(match)))
    their_w, their_en = _cells(other, "c_w", every, K, match), _cells(other, "c_en", every, K, match)
    _update_cells(t, "c_w", rows, K, match, lambda w: np.where(u[0] <= 0.5, their_w, w))

    def cross_enabled(en: np.ndarray) -> np.ndarray:
        pick = np.where(u[1] > 0.5, en, their_en) & (u[2] >= 0.75)
        return np.where(en & their_en, en, pick)

    _update_cells(t, "c_en", rows, K, match, cross_enabled)
    nmatch = np.flatnonzero(_flat(t, "n_on", rows, N) & _flat(other, "n_on", every, N))
    un = rng.random((5, len(nmatch)))
    for i, f in enumerate(("n_bias", "n_resp", "n_act", "n_agg", "n_tc")):
        theirs, take = _cells(other, f, every, N, nmatch), un[i] <= 0.5
        _update_cells(t, f, rows, N, nmatch, lambda mine, k=take, o=theirs: np.where(k, o, mine))


# ---- attribute mutation of whole rows ------------------------------------------------------------------
def mutate_attributes(t: GeneTable, rows: slice | np.ndarray, config: GenomeConfig,
                      rng: np.random.Generator) -> None:
    """Every gene of rows ``rows``: weight and enabled, then the node attributes (only cells that hold a
    gene are drawn for, so the cost follows the number of genes, not rows x columns)."""
    a = config.attrs
    rows = _rows(t, rows)
    held = np.flatnonzero(_flat(t, "c_on", rows, t.K))
    _update_cells(t, "c_w", rows, t.K, held, lambda v: mutate_float(v, a["weight"], rng))
    _update_cells(t, "c_en", rows, t.K, held, lambda v: mutate_bool(v, a["enabled"], rng))
    held = np.flatnonzero(_flat(t, "n_on", rows, t.N))
    for attrs, mutate in ((FLOAT_NODE_ATTRS, mutate_float), (CHOICE_NODE_ATTRS, mutate_choice)):
        for name, field in attrs:
            _update_cells(t, field, rows, t.N, held, lambda v, m=mutate, r=a[name]: m(v, r, rng))


# ---- structural mutations, one row at a time ------------------------------------------------------------
def _new_node(t: GeneTable, row: int, key: int, config: GenomeConfig, rng: np.random.Generator) -> int:
    """Give ``row`` a freshly initialised gene for node ``key``; returns its column."""
    c = t.node_column(key)
    a = config.attrs
    t.n_on[row, c] = True
    for name, field in FLOAT_NODE_ATTRS:
        getattr(t, field)[row, c] = float_init(a[name], rng)
    for name, field in CHOICE_NODE_ATTRS:
        getattr(t, field)[row, c] = choice_init(a[name], rng)
    return c


def _set_connection(t: GeneTable, row: int, key: tuple[int, int], weight: float, enabled: bool,
                    innovation: int) -> None:
    c = t.conn_column(key)
    t.c_on[row, c], t.c_w[row, c], t.c_en[row, c], t.c_innov[row, c] = True, weight, enabled, innovation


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
    K = t.K
    cols = np.flatnonzero(t.c_on[row, :K] & (t.conn_in[:K] >= 0))  # connections leaving a node gene
    return creates_cycle(zip(t.conn_in[cols].tolist(), t.conn_out[cols].tolist(), strict=True), key)


def add_node(t: GeneTable, row: int, config: GenomeConfig, tracker: InnovationTracker,
             rng: np.random.Generator) -> int | None:
    """``mutate_add_node``: split a random connection (enabled or not); the new node starts at bias 0."""
    cols = np.flatnonzero(t.c_on[row, : t.K])
    if not len(cols):
        if config.surer:
            add_connection(t, row, config, tracker, rng)
        return None
    c = int(cols[rng.integers(len(cols))])
    i, o, w = int(t.conn_in[c]), int(t.conn_out[c]), float(t.c_w[row, c])
    key = tracker.split_node_key((i, o), RowNodes(t, row))
    node = _new_node(t, row, key, config, rng)  # may grow the arrays: index them only afterwards
    t.n_bias[row, node] = 0.0
    t.c_en[row, c] = False
    _set_connection(t, row, (i, key), 1.0, True, tracker.get_innovation_number(i, key, "add_node_in"))
    _set_connection(t, row, (key, o), w, True, tracker.get_innovation_number(key, o, "add_node_out"))
    return key


def add_connection(t: GeneTable, row: int, config: GenomeConfig, tracker: InnovationTracker,
                   rng: np.random.Generator) -> tuple[int, int] | None:
    """``mutate_add_connection``: one random (source, target) try, rejected as the object engine does."""
    nodes = t.node_key[np.flatnonzero(t.n_on[row, : t.N])].tolist()
    if not nodes:
        return None
    out_node = nodes[int(rng.integers(len(nodes)))]
    outputs = _outputs(config)
    n_in = len(config.input_key_tuple)
    hidden = [k for k in nodes if k not in outputs]
    j = int(rng.integers(n_in + len(hidden)))
    in_node = config.input_key_tuple[j] if j < n_in else hidden[j - n_in]
    key = (in_node, out_node)
    c = t.conn_col.get(key)
    if c is not None and t.c_on[row, c]:
        if config.surer:
            t.c_en[row, c] = True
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
    hidden = [k for k in t.node_key[np.flatnonzero(t.n_on[row, : t.N])].tolist() if k not in outputs]
    if not hidden:
        return None
    key = hidden[int(rng.integers(len(hidden)))]
    K = t.K
    t.c_on[row, :K] &= (t.conn_in[:K] != key) & (t.conn_out[:K] != key)
    t.n_on[row, t.node_col[key]] = False
    return key


def delete_connection(t: GeneTable, row: int, rng: np.random.Generator) -> tuple[int, int] | None:
    """``mutate_delete_connection``: a random connection gene, enabled or not."""
    cols = np.flatnonzero(t.c_on[row, : t.K])
    if not len(cols):
        return None
    c = int(cols[rng.integers(len(cols))])
    t.c_on[row, c] = False
    return int(t.conn_in[c]), int(t.conn_out[c])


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
