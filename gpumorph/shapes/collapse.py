"""Edge collapses: remove interior vertices that crowd their neighbours, in both shapes.

Collapsing the edge (u, v) moves u onto v (in both shapes), deletes the two triangles on the
edge and gives u's other triangles to v. It is made only where the edge is short in both
shapes, the link condition holds (u and v share exactly the two neighbours opposite the edge,
so the surface stays a disc), and every changed triangle keeps positive area and at least
the quality it had (or a floor) in both shapes. Collapses in one pass are at least three
edges apart, so they cannot interfere.
"""
from __future__ import annotations

import numpy as np

from gpumorph.shapes import meshops
from gpumorph.shapes.sizing import length_ratio

# Edges shorter than this fraction of the target length (see length_ratio) may be collapsed.
COLLAPSE_RATIO = 0.55


def _csr(keys: np.ndarray, values: np.ndarray, n: int):
    order = np.argsort(keys, kind="stable")
    return np.searchsorted(keys[order], np.arange(n + 1)), values[order]


def _rows(offsets: np.ndarray, rows: np.ndarray):
    """For CSR offsets and some rows: (which row of ``rows`` each entry is for, flat entries)."""
    counts = offsets[rows + 1] - offsets[rows]
    owner = np.repeat(np.arange(len(rows)), counts)
    start = np.repeat(offsets[rows] - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
    return owner, start + np.arange(counts.sum())


def collapse_short(F: np.ndarray, shapes: list, boundary: np.ndarray, sizes, floor: float):
    """One pass. floor: a quality (squared sine of the smallest angle) that a collapse may
    always reach even where the triangles were better. Returns (F, shapes, boundary, count)."""
    n, m = len(boundary), len(F)
    E, T, _ = meshops.edge_table(F)
    inner = T[:, 1] >= 0
    ratio = length_ratio(shapes, sizes, E)
    short = inner & (ratio < COLLAPSE_RATIO)
    u = np.concatenate([E[short, 0], E[short, 1]])
    v = np.concatenate([E[short, 1], E[short, 0]])
    edge = np.concatenate([np.flatnonzero(short)] * 2)
    keep = ~boundary[u]
    u, v, edge = u[keep], v[keep], edge[keep]
    if len(u) == 0:
        return F, shapes, boundary, 0
    k = len(u)
    nb_off, nbrs = meshops.vertex_neighbours(F, n)
    edge_keys = np.sort(E[:, 0] * n + E[:, 1])
    # Link condition: count u's neighbours w that are also v's neighbours.
    cand, at = _rows(nb_off, u)
    w = nbrs[at]
    vv = v[cand]
    pair = np.minimum(w, vv) * n + np.maximum(w, vv)
    common = np.bincount(cand[np.isin(pair, edge_keys) & (w != vv)], minlength=k)
    ok = common == 2
    # The triangles that change: u's, except the two on the edge, with u replaced by v.
    tri_off, tri_of = _csr(F.ravel(), np.repeat(np.arange(m), 3), n)
    tcand, at = _rows(tri_off, u)
    tris = tri_of[at]
    changed = ~(F[tris] == v[tcand, None]).any(axis=1)
    new = np.where(F[tris] == u[tcand, None], v[tcand, None], F[tris])
    before = np.full(k, np.inf)
    np.minimum.at(before, tcand, meshops.worst_quality(shapes, F[tris]))
    after = np.full(k, np.inf)
    np.minimum.at(after, tcand[changed], meshops.worst_quality(shapes, new[changed]))
    ok &= (after > 0) & (after >= np.minimum(before, floor))
    gain = np.where(ok, COLLAPSE_RATIO - ratio[edge] + 1e-9, -1.0)
    # Claims: u and its neighbours, so chosen collapses are three edges apart.
    claim_cand = np.concatenate([np.arange(k), cand])
    claim_item = np.concatenate([u, w])
    chosen = meshops.independent_claims(gain, claim_cand, claim_item, n)
    if not chosen.any():
        return F, shapes, boundary, 0
    cu, cv = u[chosen], v[chosen]
    dead = np.zeros(m, dtype=bool)
    dead[T[edge[chosen], 0]] = True
    dead[T[edge[chosen], 1]] = True
    target = np.arange(n)
    target[cu] = cv
    F = target[F[~dead]]
    alive = np.ones(n, dtype=bool)
    alive[cu] = False
    index = np.cumsum(alive) - 1
    return index[F], [X[alive] for X in shapes], boundary[alive], int(chosen.sum())
