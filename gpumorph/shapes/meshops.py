"""Vectorised local operations on a triangle mesh drawn in one or more shapes at once.

A compatible pair is one triangle list F over vertices drawn twice (source and target): an
operation is applied only where its result is valid in every drawing. Each pass rebuilds the
edge table, picks an independent set of operations (no two touching one triangle, ranked by
gain) and applies them all with numpy, so a pass costs O(m log m) at any size.
"""
from __future__ import annotations

import numpy as np


# A flip must raise the quality of its two triangles by at least this fraction.
FLIP_GAIN = 1e-6


def edge_table(F: np.ndarray):
    """Undirected edges of F (m, 3) and the one or two triangles on each.

    Returns E (e, 2) vertex pairs (low, high); T (e, 2) the triangles (T[:, 1] = -1 on the
    boundary); C (e, 2) in each of them the corner opposite the edge. In T[:, 0] the edge runs
    from corner C+1 to C+2, in T[:, 1] the other way.
    """
    tail = F.ravel()
    head = F[:, [1, 2, 0]].ravel()
    lo, hi = np.minimum(tail, head), np.maximum(tail, head)
    key = lo.astype(np.int64) * (int(F.max()) + 1) + hi
    order = np.argsort(key)
    key = key[order]
    first = np.ones(len(key), dtype=bool)
    first[1:] = key[1:] != key[:-1]
    starts = np.flatnonzero(first)
    counts = np.diff(np.append(starts, len(key)))
    if (counts > 2).any():
        raise ValueError("an edge is shared by more than two triangles")
    h0 = order[starts]
    h1 = np.where(counts == 2, order[np.minimum(starts + 1, len(order) - 1)], -1)
    E = np.stack([lo[h0], hi[h0]], axis=1)
    T = np.stack([h0 // 3, np.where(h1 >= 0, h1 // 3, -1)], axis=1)
    # Half-edge 3t + k runs from corner k to k + 1; the corner opposite it is k + 2.
    C = np.stack([(h0 % 3 + 2) % 3, np.where(h1 >= 0, (h1 % 3 + 2) % 3, -1)], axis=1)
    return E, T, C


def independent(gain: np.ndarray, owners: list, m: int) -> np.ndarray:
    """A maximal set of candidates (gain > 0) no two of which touch one triangle (owners:
    arrays of triangle indices per candidate, -1 for none), higher gains first."""
    k = len(gain)
    cand = np.concatenate([np.arange(k)[t >= 0] for t in owners])
    item = np.concatenate([t[t >= 0] for t in owners])
    return independent_claims(gain, cand, item, m)


def independent_claims(gain: np.ndarray, cand: np.ndarray, item: np.ndarray, n_items: int) -> np.ndarray:
    """A maximal set of candidates (gain > 0) whose claimed items (pairs cand[i] claims
    item[i]) are disjoint, higher gains first: repeatedly keep the candidates that rank first
    on all their items and drop those they block."""
    k = len(gain)
    rank = np.empty(k, dtype=np.int64)
    rank[np.lexsort((np.arange(k), gain))] = np.arange(k)
    alive = gain > 0
    chosen = np.zeros(k, dtype=bool)
    taken = np.zeros(n_items, dtype=bool)
    while alive.any():
        live = alive[cand]
        best = np.full(n_items, -1, dtype=np.int64)
        np.maximum.at(best, item[live], rank[cand[live]])
        lost = np.bincount(cand[live & (best[item] != rank[cand])], minlength=k) > 0
        win = alive & ~lost
        chosen |= win
        taken[item[win[cand]]] = True
        blocked = np.bincount(cand[taken[item]], minlength=k) > 0
        alive &= ~blocked & ~win
    return chosen


def quality(X: np.ndarray, F: np.ndarray, margin: float = 1e-10) -> np.ndarray:
    """(m,) the squared sine of each triangle's smallest angle, 0 where the triangle is not
    positive (doubled area at most ``margin`` times its longest side squared); the smallest
    angle is at most 60 degrees, where the sine grows with it, so this orders triangles as
    the smallest angle does."""
    x, y = X[:, 0], X[:, 1]
    i, j, k = F[:, 0], F[:, 1], F[:, 2]
    ax, ay = x[i], y[i]
    abx, aby = x[j] - ax, y[j] - ay
    acx, acy = x[k] - ax, y[k] - ay
    bcx, bcy = acx - abx, acy - aby
    l0 = abx * abx + aby * aby
    l1 = acx * acx + acy * acy
    l2 = bcx * bcx + bcy * bcy
    area2 = abx * acy - aby * acx
    shortest = np.minimum(np.minimum(l0, l1), l2)
    longest = np.maximum(np.maximum(l0, l1), l2)
    # The smallest angle is opposite the shortest side: sin = area2 / (the other two sides).
    with np.errstate(divide="ignore", invalid="ignore"):
        q = area2 * area2 * shortest / (l0 * l1 * l2)
    return np.where(area2 > margin * longest, q, 0.0)


def worst_quality(shapes, F: np.ndarray) -> np.ndarray:
    """(m,) the quality (see :func:`quality`) of each triangle in the worst of the shapes."""
    q = quality(shapes[0], F)
    for X in shapes[1:]:
        q = np.minimum(q, quality(X, F))
    return q


def _flip_candidates(F, shapes, E, T, C):
    inner = np.flatnonzero(T[:, 1] >= 0)
    t1, t2 = T[inner, 0], T[inner, 1]
    c1, c2 = C[inner, 0], C[inner, 1]
    c = F[t1, c1]
    a = F[t1, (c1 + 1) % 3]
    b = F[t1, (c1 + 2) % 3]
    d = F[t2, c2]
    new1 = np.stack([a, d, c], axis=1)
    new2 = np.stack([d, b, c], axis=1)
    q = worst_quality(shapes, F)
    old = np.minimum(q[t1], q[t2])
    new = np.minimum(worst_quality(shapes, new1), worst_quality(shapes, new2))
    gain = np.where(new > 0, new - old * (1 + FLIP_GAIN) - 1e-12, -1.0)
    return inner, t1, t2, new1, new2, gain


def flip_pass(F: np.ndarray, shapes, *, rounds: int = 100) -> tuple[np.ndarray, int]:
    """Flip interior edges while a flip raises the smallest angle of its two triangles in the
    worst of the shapes; a flip that is not valid (strictly convex quad) in every shape is never
    made. Returns (F, flips made)."""
    F = F.copy()
    total = 0
    for _ in range(rounds):
        E, T, C = edge_table(F)
        inner, t1, t2, new1, new2, gain = _flip_candidates(F, shapes, E, T, C)
        chosen = independent(gain, [t1, t2], len(F))
        if not chosen.any():
            break
        F[t1[chosen]] = new1[chosen]
        F[t2[chosen]] = new2[chosen]
        total += int(chosen.sum())
    return F, total


def split_edges(F, shapes, boundary, edges, T, C, fractions=None):
    """Split the given edges (rows of the edge table: E-rows ``edges`` with triangles T and
    corners C, no two edges in one triangle) at ``fractions`` along them (default 1/2) in
    every shape. A split of an edge inside its triangles is always valid.
    Returns (F, shapes, boundary)."""
    k = len(edges)
    if k == 0:
        return F, shapes, boundary
    n = len(boundary)
    t1, t2 = T[:, 0], T[:, 1]
    c1 = C[:, 0]
    a = F[t1, (c1 + 1) % 3]
    b = F[t1, (c1 + 2) % 3]
    c = F[t1, c1]
    w = np.full(k, 0.5) if fractions is None else np.asarray(fractions, dtype=float)
    x = n + np.arange(k)
    shapes = [np.concatenate([X, X[a] + w[:, None] * (X[b] - X[a])]) for X in shapes]
    boundary = np.concatenate([boundary, t2 < 0])
    F = F.copy()
    F[t1] = np.stack([a, x, c], axis=1)
    added = [np.stack([x, b, c], axis=1)]
    inner = t2 >= 0
    if inner.any():
        s, ci = t2[inner], C[inner, 1]
        d = F[s, ci]
        F[s] = np.stack([b[inner], x[inner], d], axis=1)
        added.append(np.stack([x[inner], a[inner], d], axis=1))
    return np.concatenate([F] + added), shapes, boundary


def vertex_neighbours(F: np.ndarray, n: int):
    """CSR (offsets, neighbours) of the edge graph."""
    E, _, _ = edge_table(F)
    both = np.concatenate([E, E[:, ::-1]])
    order = np.argsort(both[:, 0], kind="stable")
    both = both[order]
    offsets = np.searchsorted(both[:, 0], np.arange(n + 1))
    return offsets, both[:, 1]
