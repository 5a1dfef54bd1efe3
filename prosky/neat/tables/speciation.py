"""Speciation of table rows: ``SpeciesSet.speciate``'s algorithm, its distances as matrices."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from prosky.neat.config import Config
from prosky.neat.species import SpeciesSet
from prosky.neat.tables.distance import Distances
from prosky.neat.tables.gene_table import GeneTable


def speciate(t: GeneTable, keys: np.ndarray, members: Sequence[Any], reps: dict[int, int],
             species_set: SpeciesSet, generation: int, config: Config) -> tuple[dict[int, int], list[float]]:
    """Partition genomes (rows 0..len(keys)-1 of ``t``) into ``species_set``'s species, in place.

    ``reps`` maps each existing species to the row of its old representative (any row of ``t``);
    ``members[r]`` is the object stored as row r's species member. Exactly ``SpeciesSet.speciate``:
    each existing species (in key order) takes as new representative the unassigned genome closest
    to its old one; then every other genome (in key order) joins the species with the closest new
    representative if that distance is below ``compatibility_threshold`` (first such species on
    ties), else founds a new species. Returns (species key -> row of its new representative, the
    distances computed).
    """
    gc = config.genome
    threshold = config.species_set.compatibility_threshold
    P = len(keys)
    order = np.argsort(keys, kind="stable")  # rows in ascending genome key
    to_all = Distances(t, order, gc)  # every genome's genes, gathered once for all the distances below
    free = np.ones(P, bool)
    new_reps: dict[int, int] = {}
    seen: list[np.ndarray] = []
    old = sorted(species_set.species)
    if old:
        d_old = to_all.of([reps[sid] for sid in old])  # columns in key order
        seen.append(d_old.ravel())
        for j, sid in enumerate(old):
            if not free.any():
                break
            k = int(np.argmin(np.where(free[order], d_old[j], np.inf)))
            new_reps[sid] = int(order[k])
            free[order[k]] = False
    rest_cols = np.flatnonzero(free[order])
    rest = order[rest_cols]  # unassigned rows, ascending key
    sids = list(new_reps)
    groups: dict[int, list[int]] = {sid: [row] for sid, row in new_reps.items()}
    d = to_all.of(list(new_reps.values()))[:, rest_cols] if sids else np.zeros((0, len(rest)))
    pos = 0
    while pos < len(rest):
        near = np.where(d < threshold, d, np.inf)  # first closest species under the threshold
        best = near.argmin(0) if sids else np.zeros(len(rest), np.int64)
        lonely = np.flatnonzero(~np.isfinite(near.min(0))[pos:]) if sids else [0]
        end = pos + int(lonely[0]) if len(lonely) else len(rest)
        for i in range(pos, end):
            groups[sids[best[i]]].append(int(rest[i]))
        if end == len(rest):
            break
        sid = species_set.next_species_key  # rest[end] founds a species
        species_set.next_species_key += 1
        new_reps[sid] = int(rest[end])
        groups[sid] = [int(rest[end])]
        sids.append(sid)
        d = np.vstack([d, to_all.of([rest[end]])[:, rest_cols]])
        pos = end + 1
    seen.append(d.ravel())
    key = keys.tolist()
    species_set.install({sid: key[r] for sid, r in new_reps.items()},
                        {sid: [key[r] for r in rows] for sid, rows in groups.items()},
                        {key[r]: members[r] for r in range(P)}, generation)
    return new_reps, np.concatenate(seen).tolist()
