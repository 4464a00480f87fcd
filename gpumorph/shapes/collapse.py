"""Edge collapses: remove interior vertices that crowd their neighbours, in both shapes.

Collapsing the edge (u, v) moves u onto v, or both onto the edge's midpoint (in both shapes),
deletes the two triangles on the edge and gives u's other triangles to v. It is made only where the edge is short in both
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


def _moved_quality(shapes, F, tris, owner, u, v, positions):
    """Per entry (triangle tris[i] of candidate owner[i]): its worst quality over the shapes
    once u is replaced by v and v stands at positions[k][owner] in shape k."""
    T = F[tris]
    ids = np.where(T == u[owner, None], v[owner, None], T)
    at_v = ids == v[owner, None]
    local = np.arange(3 * len(T)).reshape(-1, 3)
    q = None
    for X, pos in zip(shapes, positions):
        pts = X[ids]
        pts[at_v] = np.repeat(pos[owner], at_v.sum(axis=1), axis=0)
        qk = meshops.quality(pts.reshape(-1, 2), local)
        q = qk if q is None else np.minimum(q, qk)
    return q


def collapse_short(F: np.ndarray, shapes: list, boundary: np.ndarray, sizes, floor: float):
    """One pass. floor: a quality (squared sine of the smallest angle) that a collapse may
    always reach even where the triangles were better. Each short edge is tried both ways
    onto an end (u onto v, v staying) and, with both ends inside, onto its midpoint.
    Returns (F, shapes, boundary, count)."""
    n, m = len(boundary), len(F)
    E, T, _ = meshops.edge_table(F)
    inner = T[:, 1] >= 0
    ratio = length_ratio(shapes, sizes, E)
    short = np.flatnonzero(inner & (ratio < COLLAPSE_RATIO))
    both_inside = short[~boundary[E[short, 0]] & ~boundary[E[short, 1]]]
    u = np.concatenate([E[short, 0], E[short, 1], E[both_inside, 0]])
    v = np.concatenate([E[short, 1], E[short, 0], E[both_inside, 1]])
    edge = np.concatenate([short, short, both_inside])
    middle = np.concatenate([np.zeros(2 * len(short), dtype=bool), np.ones(len(both_inside), dtype=bool)])
    keep = ~boundary[u]
    u, v, edge, middle = u[keep], v[keep], edge[keep], middle[keep]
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
    # The triangles that change: u's (and v's, when v moves to the midpoint), except the two
    # on the edge, which go.
    positions = [np.where(middle[:, None], (X[u] + X[v]) / 2, X[v]) for X in shapes]
    tri_off, tri_of = _csr(F.ravel(), np.repeat(np.arange(m), 3), n)
    owner_u, at_u = _rows(tri_off, u)
    mid = np.flatnonzero(middle)
    owner_v, at_v = _rows(tri_off, v[mid])
    owner = np.concatenate([owner_u, mid[owner_v]])
    tris = tri_of[np.concatenate([at_u, at_v])]
    T3 = F[tris]
    gone = (T3 == u[owner, None]).any(axis=1) & (T3 == v[owner, None]).any(axis=1)
    before = np.full(k, np.inf)
    np.minimum.at(before, owner, meshops.worst_quality(shapes, T3))
    after = np.full(k, np.inf)
    np.minimum.at(after, owner[~gone], _moved_quality(shapes, F, tris[~gone], owner[~gone], u, v, positions))
    ok &= (after > 0) & (after >= np.minimum(before, floor))
    # Shorter edges first; onto the midpoint before onto an end.
    gain = np.where(ok, COLLAPSE_RATIO - ratio[edge] + 1e-9 + 1e-6 * middle, -1.0)
    # Claims: u, v and their neighbours, so chosen collapses are three edges apart.
    cand_v, at_nv = _rows(nb_off, v)
    claim_cand = np.concatenate([np.arange(k), np.arange(k), cand, cand_v])
    claim_item = np.concatenate([u, v, w, nbrs[at_nv]])
    chosen = meshops.independent_claims(gain, claim_cand, claim_item, n)
    if not chosen.any():
        return F, shapes, boundary, 0
    cu, cv = u[chosen], v[chosen]
    shapes = [X.copy() for X in shapes]
    for X, pos in zip(shapes, positions):
        X[cv] = pos[chosen]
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
