"""Triangulations of one polygon without new points, and which chords lie inside it.

Polygons are rings (n, 2), counter-clockwise, simple or weakly simple: a polygon with holes
cut open along bridges visits each bridge end twice, at one position. Every test takes the
two visits apart by the angle each one owns (the cone between its ring neighbours), so a
coincident copy never blocks or admits a chord it should not.
"""
from __future__ import annotations

import heapq

import numpy as np

from gpumorph.mesh import MeshError
from gpumorph.shapes import geometry as geo
from gpumorph.shapes import meshops


def _orient(a, b, c):
    return geo.cross(b - a, c - a)


def in_cone(X: np.ndarray, prev: np.ndarray, nxt: np.ndarray, i: np.ndarray, j: np.ndarray, tol: float):
    """Whether the direction from ring point i to point j lies strictly inside the polygon's
    angle at i (between its edge to nxt[i] and its edge from prev[i])."""
    a, b = X[i], X[j]
    a0, a1 = X[prev[i]], X[nxt[i]]
    convex = _orient(a0, a, a1) > tol
    strict_convex = (_orient(a, b, a0) > tol) & (_orient(b, a, a1) > tol)
    reflex = ~((_orient(a, b, a1) >= -tol) & (_orient(b, a, a0) >= -tol))
    return np.where(convex, strict_convex, reflex)


def chords_inside(X: np.ndarray, I, J) -> np.ndarray:
    """(k,) whether each chord from ring point I to ring point J lies inside the polygon X:
    inside the angle at both ends, and meeting no edge except at its own end points."""
    I, J = np.asarray(I, dtype=np.int64), np.asarray(J, dtype=np.int64)
    n = len(X)
    scale = geo.scale_of(X)
    tol = geo.EPS * scale * scale
    prev, nxt = (np.arange(n) - 1) % n, (np.arange(n) + 1) % n
    ok = (I != J) & (nxt[I] != J) & (prev[I] != J)
    ok &= ~(np.abs(X[I] - X[J]) <= geo.EPS * scale).all(axis=1)
    ok &= in_cone(X, prev, nxt, I, J, tol) & in_cone(X, prev, nxt, J, I, tol)
    idx = np.flatnonzero(ok)
    if len(idx) == 0:
        return ok
    p0, p1 = X[I[idx]], X[J[idx]]
    pairs = geo.crossing_pairs(p0, p1, X, X[nxt], tol)
    if len(pairs):
        c, e = pairs[:, 0], pairs[:, 1]
        s0, s1 = p0[c], p1[c]
        q0, q1 = X[e], X[nxt[e]]
        near = geo.EPS * scale
        # An edge that touches the chord only at one of the chord's end positions (a ring
        # neighbour, or a bridge copy) does not block it; one that runs along it does.
        harmless = np.zeros(len(c), dtype=bool)
        for end, far in ((s0, s1), (s1, s0)):
            for q, other in ((q0, q1), (q1, q0)):
                at = (np.abs(q - end) <= near).all(axis=1)
                along = (np.abs(_orient(s0, s1, other)) <= tol) & _between(other, s0, s1, near)
                along |= (np.abs(_orient(q0, q1, far)) <= tol) & _between(far, q0, q1, near)
                harmless |= at & ~along
        blocked = np.unique(c[~harmless])
        ok[idx[blocked]] = False
    return ok


def _between(p, a, b, near):
    lo, hi = np.minimum(a, b) - near, np.maximum(a, b) + near
    return (p >= lo).all(axis=1) & (p <= hi).all(axis=1)


def triangulate_ring(X: np.ndarray, name: str = "polygon") -> np.ndarray:
    """A triangulation of the polygon X (n, 2) without new points: ear clipping, the ear with
    the largest smallest angle first, then Delaunay flips. Returns (n - 2, 3) ring indices,
    counter-clockwise."""
    n = len(X)
    if n == 3:
        return np.array([[0, 1, 2]], dtype=np.int64)
    fast = _delaunay_triangulation(X)
    if fast is not None:
        return fast
    return _ear_clipping(X, name)


def _delaunay_triangulation(X: np.ndarray):
    """The constrained Delaunay triangulation of X when it is the Delaunay triangulation of
    its points restricted to the inside (every ring side a Delaunay edge), else None."""
    from scipy.spatial import Delaunay, QhullError

    n = len(X)
    try:
        D = Delaunay(X)
    except (QhullError, ValueError):
        return None
    if len(D.coplanar):  # coincident points (a cut-open polygon): not this way
        return None
    S = D.simplices.astype(np.int64)
    E, _, _ = meshops.edge_table(S)
    keys = E[:, 0] * n + E[:, 1]
    i = np.arange(n)
    j = (i + 1) % n
    sides = np.minimum(i, j) * n + np.maximum(i, j)
    if not np.isin(sides, keys).all():
        return None
    # With every side present, a triangle is inside exactly when its corners, taken in ring
    # order, turn counter-clockwise.
    R = np.sort(S, axis=1)
    F = R[geo.doubled_areas(X, R) > 0]
    if len(F) != n - 2 or not geo.positive(X, F, geo.EPS).all():
        return None
    return F


def _ear_clipping(X: np.ndarray, name: str) -> np.ndarray:
    n = len(X)
    scale = geo.scale_of(X)
    tol = geo.EPS * scale * scale
    near = geo.EPS * scale
    prev = [(v - 1) % n for v in range(n)]
    nxt = [(v + 1) % n for v in range(n)]
    alive = np.ones(n, dtype=bool)
    xs, ys = X[:, 0].tolist(), X[:, 1].tolist()

    def orient(i, j, k):
        return (xs[j] - xs[i]) * (ys[k] - ys[i]) - (ys[j] - ys[i]) * (xs[k] - xs[i])

    def cone(i, j):  # in_cone for one chord, in plain floats
        i0, i1 = prev[i], nxt[i]
        if orient(i0, i, i1) > tol:
            return orient(i, j, i0) > tol and orient(j, i, i1) > tol
        return not (orient(i, j, i1) >= -tol and orient(j, i, i0) >= -tol)

    def coincident(k, corners):
        return any(abs(xs[k] - xs[c]) <= near and abs(ys[k] - ys[c]) <= near for c in corners)

    by_x = np.argsort(X[:, 0], kind="stable")
    sorted_x = X[by_x, 0]
    reflex = np.array([orient(prev[v], v, nxt[v]) <= tol for v in range(n)])

    def ear_quality(v):
        p, q = prev[v], nxt[v]
        if orient(p, v, q) <= tol or not (cone(p, q) and cone(q, p)):
            return None
        # Only a reflex vertex can lie inside an ear: look at those within its x range.
        lo = int(np.searchsorted(sorted_x, min(xs[p], xs[v], xs[q]) - near, side="left"))
        hi = int(np.searchsorted(sorted_x, max(xs[p], xs[v], xs[q]) + near, side="right"))
        others = by_x[lo:hi]
        others = others[alive[others] & reflex[others]].tolist()
        ymin, ymax = min(ys[p], ys[v], ys[q]) - near, max(ys[p], ys[v], ys[q]) + near
        for k in others:
            if not ymin <= ys[k] <= ymax or k in (p, v, q):
                continue
            if orient(p, v, k) >= -tol and orient(v, q, k) >= -tol and orient(q, p, k) >= -tol:
                if not coincident(k, (p, v, q)):
                    return None
        return _smallest_angle((xs[p], ys[p]), (xs[v], ys[v]), (xs[q], ys[q]))

    heap = []

    def push(v):
        q = ear_quality(v)
        if q is not None:
            heapq.heappush(heap, (-q, v, prev[v], nxt[v]))

    for v in range(n):
        push(v)
    triangles = []
    remaining = n
    while remaining > 3:
        if not heap:
            raise MeshError(f"{name}: could not triangulate the polygon (no ear left; is it simple?)")
        _, v, p, q = heapq.heappop(heap)
        # Clipping elsewhere never spoils an ear whose neighbours are unchanged.
        if not alive[v] or prev[v] != p or nxt[v] != q:
            continue
        triangles.append((p, v, q))
        alive[v] = False
        nxt[p], prev[q] = q, p
        remaining -= 1
        for w in (p, q):
            reflex[w] = orient(prev[w], w, nxt[w]) <= tol
        push(p)
        push(q)
    v = int(np.flatnonzero(alive)[0])
    triangles.append((prev[v], v, nxt[v]))
    F = np.array(triangles, dtype=np.int64)
    F, _ = meshops.flip_pass(F, [X])
    return F


def _smallest_angle(a, b, c) -> float:
    """The smallest angle of the triangle a, b, c (radians), in plain floats."""
    import math

    la, lb, lc = math.dist(b, c), math.dist(c, a), math.dist(a, b)
    area2 = abs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
    # The smallest angle is opposite the shortest side: sin = 2 area / (product of the others).
    sides = sorted((la, lb, lc))
    return math.asin(min(1.0, area2 / max(sides[1] * sides[2], 1e-300)))


def diagonals(F: np.ndarray, n: int) -> np.ndarray:
    """(k, 2) the interior edges (i < j) of a triangulation of an n-ring that are not ring sides."""
    E, T, _ = meshops.edge_table(F)
    E = E[T[:, 1] >= 0]
    side = ((E[:, 1] - E[:, 0]) % n == 1) | ((E[:, 0] - E[:, 1]) % n == 1)
    return E[~side]
