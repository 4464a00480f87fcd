"""A compatible triangulation of two polygons with the same number of vertices, valid in both.

1. Chords inside both polygons cut them alike (greedily, the chords of either polygon's own
   constrained Delaunay triangulation first, any chord for small pieces): pieces that are
   triangles are done.
2. A piece that no common chord cuts is triangulated in each polygon on its own, and the two
   triangulations are overlaid on one convex polygon (Aronov, Seidel & Souvaine 1993): put
   the piece's corners on a circle, where each triangulation's chords are straight; two chords
   cross exactly when their ends interleave around the circle. Each face of the overlay (a
   triangle of one meets a triangle of the other) is convex on the circle and, drawn back in
   each polygon with its crossings placed along that polygon's own chords, convex there too:
   a fan of it is valid in both. The crossings are the new (Steiner) vertices.
"""
from __future__ import annotations

import numpy as np

from gpumorph.mesh import MeshError
from gpumorph.shapes import geometry as geo
from gpumorph.shapes.polygon import chords_inside, diagonals, triangulate_ring

# Pieces with at most this many corners try every chord, not only the two triangulations' own.
ALL_CHORDS_LIMIT = 48


def compatible_triangulation(P: np.ndarray, Q: np.ndarray, name: str = "shapes"):
    """Triangles valid in both rings P and Q (n, 2), both counter-clockwise.

    Returns (F (m, 3), P_new (k, 2), Q_new (k, 2)): vertices n.. n+k-1 are the new points.
    """
    n = len(P)
    triangles: list = []
    new_p: list = []
    new_q: list = []
    pieces = [np.arange(n)]
    while pieces:
        piece = pieces.pop()
        if len(piece) == 3:
            triangles.append(piece[None, :])
            continue
        sub_p, sub_q = P[piece], Q[piece]
        tri_p = triangulate_ring(sub_p, name)
        tri_q = triangulate_ring(sub_q, name)
        cut = _common_chords(sub_p, sub_q, tri_p, tri_q)
        if len(cut):
            pieces.extend(piece[f] for f in split_ring(len(piece), cut))
            continue
        F, xp, xq = overlay(sub_p, sub_q, tri_p, tri_q)
        first_new = n + sum(len(x) for x in new_p)
        local = np.concatenate([piece, first_new + np.arange(len(xp))])
        triangles.append(local[F])
        new_p.append(xp)
        new_q.append(xq)
    F = np.concatenate(triangles)
    zero = np.zeros((0, 2))
    return F, (np.concatenate(new_p) if new_p else zero), (np.concatenate(new_q) if new_q else zero)


def _common_chords(P, Q, tri_p, tri_q) -> np.ndarray:
    """A maximal set of non-crossing chords (i < j) inside both rings, greedily: chords of
    both triangulations first, then of either, then (small pieces) any, shortest first."""
    n = len(P)
    dp, dq = diagonals(tri_p, n), diagonals(tri_q, n)
    candidates = [dp, dq]
    if n <= ALL_CHORDS_LIMIT:
        i, j = np.triu_indices(n, 2)
        keep = (j - i != n - 1)
        candidates.append(np.stack([i[keep], j[keep]], axis=1))
    C = np.unique(np.concatenate(candidates), axis=0)
    if len(C) == 0:
        return C
    ok = chords_inside(P, C[:, 0], C[:, 1]) & chords_inside(Q, C[:, 0], C[:, 1])
    C = C[ok]
    if len(C) == 0:
        return C
    keys = C[:, 0] * n + C[:, 1]
    in_p = np.isin(keys, dp[:, 0] * n + dp[:, 1])
    in_q = np.isin(keys, dq[:, 0] * n + dq[:, 1])
    length = np.hypot(*(P[C[:, 1]] - P[C[:, 0]]).T) / geo.scale_of(P)
    length += np.hypot(*(Q[C[:, 1]] - Q[C[:, 0]]).T) / geo.scale_of(Q)
    order = np.lexsort((length, -(in_p.astype(int) + in_q.astype(int))))
    chosen_i: list = []
    chosen_j: list = []
    ci = np.zeros(0, dtype=np.int64)
    cj = np.zeros(0, dtype=np.int64)
    for k in order:
        a, b = C[k]
        if len(ci):
            crosses = ((ci < a) & (a < cj) & (cj < b)) | ((a < ci) & (ci < b) & (b < cj))
            if crosses.any():
                continue
        chosen_i.append(a)
        chosen_j.append(b)
        ci, cj = np.array(chosen_i), np.array(chosen_j)
    return np.stack([ci, cj], axis=1)


def split_ring(n: int, chords: np.ndarray) -> list:
    """The faces (lists of ring indices, counter-clockwise) into which non-crossing chords
    cut an n-ring. Walking a face, the next vertex after arriving at v from u is v's neighbour
    with the largest ring offset from v below u's."""
    neighbours = [[(v + 1) % n, (v - 1) % n] for v in range(n)]
    for a, b in chords:
        neighbours[a].append(b)
        neighbours[b].append(a)
    ordered = [sorted(nb, key=lambda w, v=v: (w - v) % n) for v, nb in enumerate(neighbours)]
    directed = [(v, (v + 1) % n) for v in range(n)] + [(int(a), int(b)) for a, b in chords]
    directed += [(int(b), int(a)) for a, b in chords]
    used = set()
    faces = []
    for start in directed:
        if start in used:
            continue
        face = []
        u, v = start
        while (u, v) not in used:
            used.add((u, v))
            face.append(u)
            offsets = [(w - v) % n for w in ordered[v]]
            limit = (u - v) % n
            w = max((w for w, o in zip(ordered[v], offsets) if o < limit), key=lambda w: (w - v) % n)
            u, v = v, w
        faces.append(np.array(face, dtype=np.int64))
    return faces


def overlay(P, Q, tri_p, tri_q):
    """Overlay two triangulations of one n-ring (ring indices) on a circle; returns
    (F over ring indices and n + crossing index, crossing points in P, in Q)."""
    n = len(P)
    angle = 2 * np.pi * np.arange(n) / n
    D = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    dp, dq = diagonals(tri_p, n), diagonals(tri_q, n)
    a0, a1 = dp[:, 0][:, None], dp[:, 1][:, None]
    b0, b1 = dq[:, 0][None, :], dq[:, 1][None, :]
    crosses = ((a0 < b0) & (b0 < a1) & (a1 < b1)) | ((b0 < a0) & (a0 < b1) & (b1 < a1))
    ia, ib = np.nonzero(crosses)
    pa, pb = dp[ia], dq[ib]
    # Where the chords cross on the circle, as a fraction along each.
    da = D[pa[:, 1]] - D[pa[:, 0]]
    db = D[pb[:, 1]] - D[pb[:, 0]]
    w = D[pb[:, 0]] - D[pa[:, 0]]
    denom = geo.cross(da, db)
    s = geo.cross(w, db) / denom
    u = geo.cross(w, da) / denom
    xp = P[pa[:, 0]] + s[:, None] * (P[pa[:, 1]] - P[pa[:, 0]])
    xq = Q[pb[:, 0]] + u[:, None] * (Q[pb[:, 1]] - Q[pb[:, 0]])
    xd = D[pa[:, 0]] + s[:, None] * da
    crossing = np.full((len(dp), len(dq)), -1, dtype=np.int64)
    crossing[ia, ib] = n + np.arange(len(ia))
    positions = np.concatenate([D, xd])

    def edge_ids(tri, diag):
        """(m, 3) for each triangle side k (corner k to k+1), its index in diag or -1."""
        lo = np.minimum(tri, np.roll(tri, -1, axis=1))
        hi = np.maximum(tri, np.roll(tri, -1, axis=1))
        keys = diag[:, 0] * n + diag[:, 1]
        order = np.argsort(keys)
        at = np.searchsorted(keys[order], lo * n + hi)
        at = np.minimum(at, len(keys) - 1)
        found = keys[order][at] == lo * n + hi if len(keys) else np.zeros(lo.shape, dtype=bool)
        return np.where(found, order[at] if len(keys) else 0, -1)

    ep, eq = edge_ids(tri_p, dp), edge_ids(tri_q, dq)
    triangles = []
    for t in range(len(tri_p)):
        # Faces inside triangle t of P: one per triangle of Q meeting it.
        shared = (tri_q[:, :, None] == tri_p[t][None, None, :]).any(axis=2)
        count = shared.sum(axis=1)
        ids = np.full((len(tri_q), 9), -1, dtype=np.int64)
        for k in range(3):
            if ep[t, k] < 0:
                continue
            for l in range(3):
                col = eq[:, l]
                has = col >= 0
                ids[has, 3 * k + l] = crossing[ep[t, k], col[has]]
        count = count + (ids >= 0).sum(axis=1)
        for r in np.flatnonzero(count >= 3):
            verts = np.concatenate([tri_q[r][shared[r]], ids[r][ids[r] >= 0]])
            triangles.extend(_fan(verts, positions))
    if not triangles:
        raise MeshError("overlay produced no faces")
    return np.array(triangles, dtype=np.int64), xp, xq


def _fan(verts: np.ndarray, positions: np.ndarray) -> list:
    """Triangles of the convex face with these vertices, counter-clockwise around it."""
    verts = np.unique(verts)
    X = positions[verts]
    c = X.mean(axis=0)
    order = np.argsort(np.arctan2(X[:, 1] - c[1], X[:, 0] - c[0]))
    v = verts[order]
    return [(v[0], v[i], v[i + 1]) for i in range(1, len(v) - 1)]
