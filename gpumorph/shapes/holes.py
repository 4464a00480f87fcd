"""Holes: cut a polygon with holes open along straight bridges, the same in both shapes.

A bridge joins a vertex of the outline (or of a hole already joined) to a vertex of the next
hole and must lie inside both shapes. Walking the outline, across the bridge, round the hole
and back across the bridge gives one ring that visits the bridge's two ends twice: a weakly
simple polygon, which the chord triangulation handles like a simple one (its two visits of a
point are told apart by the angle each owns). Holes are joined nearest first.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from gpumorph.mesh import MeshError
from gpumorph.shapes import geometry as geo
from gpumorph.shapes.polygon import in_cone

# Bridge candidates per hole vertex: its nearest cut-ring vertices in each shape.
_NEAREST = 8


def cut_open(P_rings: list, Q_rings: list, name: str = "shapes"):
    """One ring per shape through all rings, joined by bridges.

    P_rings, Q_rings: the outline (counter-clockwise) then the holes (clockwise), matched
    ring for ring and point for point. Returns (sequence, bridges): ``sequence`` lists, for
    each position of the cut ring, its vertex in the concatenated rings; ``bridges`` lists
    the (outline-side vertex, hole vertex) pairs.
    """
    offsets = np.concatenate([[0], np.cumsum([len(r) for r in P_rings])])
    P_all, Q_all = np.concatenate(P_rings), np.concatenate(Q_rings)
    sequence = np.arange(offsets[1])
    remaining = list(range(1, len(P_rings)))
    bridges = []
    while remaining:
        best = None
        for h in remaining:
            found = _best_bridge(P_all, Q_all, sequence, offsets, h, remaining)
            if found is not None and (best is None or found[0] < best[0]):
                best = (found[0], h, found[1], found[2])
        if best is None:
            raise MeshError(
                f"{name}: no straight bridge from a hole to the outline lies inside both shapes "
                f"(holes {', '.join(str(h - 1) for h in remaining)}); holes this far apart in the two "
                f"shapes are not supported"
            )
        _, h, position, hole_vertex = best
        ring = np.arange(offsets[h], offsets[h + 1])
        k = hole_vertex - offsets[h]
        around = np.concatenate([ring[k:], ring[:k], ring[k : k + 1]])
        a = sequence[position]
        sequence = np.concatenate([sequence[: position + 1], around, [a], sequence[position + 1 :]])
        bridges.append((int(a), int(hole_vertex)))
        remaining.remove(h)
    return sequence, bridges


def _best_bridge(P_all, Q_all, sequence, offsets, h, remaining):
    """(score, cut-ring position, hole vertex) of the shortest valid bridge to hole h, or None."""
    hole = np.arange(offsets[h], offsets[h + 1])
    candidates = set()
    for X in (P_all, Q_all):
        tree = cKDTree(X[sequence])
        _, near = tree.query(X[hole], k=min(_NEAREST, len(sequence)))
        near = np.atleast_2d(near)
        for j, row in zip(hole, near):
            candidates.update((int(p), int(j)) for p in np.atleast_1d(row))
    for attempt in range(2):
        if attempt == 1:  # nothing near was valid: try every pair
            positions = np.arange(len(sequence))
            candidates = {(int(p), int(j)) for p in positions for j in hole}
        pairs = np.array(sorted(candidates), dtype=np.int64)
        ok = np.ones(len(pairs), dtype=bool)
        score = np.zeros(len(pairs))
        for X in (P_all, Q_all):
            ok &= _bridge_valid(X, sequence, offsets, h, remaining, pairs)
            score += np.hypot(*(X[sequence[pairs[:, 0]]] - X[pairs[:, 1]]).T) / geo.scale_of(X)
        if ok.any():
            k = int(np.argmin(np.where(ok, score, np.inf)))
            return float(score[k]), int(pairs[k, 0]), int(pairs[k, 1])
    return None


def _bridge_valid(X, sequence, offsets, h, remaining, pairs):
    """Whether each (cut-ring position, hole vertex) segment lies inside the shape X."""
    n = len(sequence)
    ring = X[sequence]
    scale = geo.scale_of(X)
    tol = geo.EPS * scale * scale
    positions, hole_vertices = pairs[:, 0], pairs[:, 1]
    prev, nxt = (np.arange(n) - 1) % n, (np.arange(n) + 1) % n
    # The cone at the cut-ring end, with the hole point appended as the chord's far end.
    extended = np.concatenate([ring, X[hole_vertices]])
    far = n + np.arange(len(pairs))
    prev_e = np.concatenate([prev, np.zeros(len(pairs), dtype=np.int64)])
    next_e = np.concatenate([nxt, np.zeros(len(pairs), dtype=np.int64)])
    ok = in_cone(extended, prev_e, next_e, positions, far, tol)
    # The cone at the hole end: outside the hole, which runs clockwise.
    start, stop = offsets[h], offsets[h + 1]
    hole = X[start:stop]
    k = len(hole)
    local = hole_vertices - start
    hole_ext = np.concatenate([hole, ring[positions]])
    hp = np.concatenate([(np.arange(k) - 1) % k, np.zeros(len(pairs), dtype=np.int64)])
    hn = np.concatenate([(np.arange(k) + 1) % k, np.zeros(len(pairs), dtype=np.int64)])
    ok &= in_cone(hole_ext, hp, hn, local, k + np.arange(len(pairs)), tol)
    # No crossing with the cut ring or any hole not yet joined (touching at its own ends is fine).
    walls = [(ring, np.roll(ring, -1, axis=0))]
    for r in remaining:
        R = X[offsets[r] : offsets[r + 1]]
        walls.append((R, np.roll(R, -1, axis=0)))
    w0 = np.concatenate([w[0] for w in walls])
    w1 = np.concatenate([w[1] for w in walls])
    idx = np.flatnonzero(ok)
    s0, s1 = ring[positions[idx]], X[hole_vertices[idx]]
    hits = geo.crossing_pairs(s0, s1, w0, w1, tol)
    if len(hits):
        near = geo.EPS * scale
        c, e = hits[:, 0], hits[:, 1]
        at_end = np.zeros(len(c), dtype=bool)
        for end in (s0[c], s1[c]):
            for q in (w0[e], w1[e]):
                at_end |= (np.abs(q - end) <= near).all(axis=1)
        # A wall meeting the bridge only at one of its ends is a neighbour there; anything
        # else (a crossing, or a wall through the bridge) rules it out.
        collinear = np.zeros(len(c), dtype=bool)
        for q in (w0[e], w1[e]):
            collinear |= (np.abs(geo.cross(s1[c] - s0[c], q - s0[c])) <= tol) & ~(
                (np.abs(q - s0[c]) <= near).all(axis=1) | (np.abs(q - s1[c]) <= near).all(axis=1)
            )
        blocked = np.unique(c[~at_end | collinear])
        ok[idx[blocked]] = False
    return ok
