"""Vertex moves that keep a mesh valid in one shape: each vertex has its own position per
shape, so source and target are smoothed apart; the triangles and the boundary stay.

A move stands only if the smallest angle of the triangles around the vertex stays positive
and does not shrink (or stays above a floor where it was better): every triangle at a moved
vertex keeps a positive angle, so nothing inverts and the mesh's smallest angle never falls
below the smaller of what it was and the floor. Moves are tried for all vertices at once and
the ones that spoil a star when taken together are undone until none does.
"""
from __future__ import annotations

import numpy as np

from gpumorph.shapes import geometry as geo
from gpumorph.shapes import meshops

# Fractions of the way toward a target that a move tries.
STEPS = (0.6, 0.3)
# Vertex optimisation stops when fewer than this fraction of the vertices still move.
SETTLED = 0.01
_ROOT3_2 = np.sqrt(3.0) / 2.0


class Stars:
    """The triangles around each vertex: corners sorted by vertex, for per-vertex minima."""

    def __init__(self, F: np.ndarray, n: int):
        self.F, self.n = F, n
        corners = F.ravel()
        self.order = np.argsort(corners)
        self.vertex = corners[self.order]
        self.tri = self.order // 3
        self.corner = self.order % 3
        offsets = np.searchsorted(self.vertex, np.arange(n + 1))
        self.count = np.diff(offsets)
        self.has = self.count > 0
        self.starts = offsets[:-1][self.has]

    def minimum(self, per_entry: np.ndarray) -> np.ndarray:
        """(n,) minimum over each vertex's entries (entries in corner order), inf if none."""
        out = np.full(self.n, np.inf)
        out[self.has] = np.minimum.reduceat(per_entry, self.starts)
        return out

    def others(self, X: np.ndarray):
        """For each entry, the coordinates of the two other corners of its triangle, in
        counter-clockwise order after the entry's vertex (for :meth:`moved_quality`)."""
        a = self.F[self.tri, (self.corner + 1) % 3]
        b = self.F[self.tri, (self.corner + 2) % 3]
        return X[a, 0], X[a, 1], X[b, 0], X[b, 1]

    def moved_quality(self, others, C: np.ndarray) -> np.ndarray:
        """(n,) each vertex's star minimum (see meshops.quality) with that vertex alone moved
        to C; others: from :meth:`others` for the unmoved positions."""
        ax, ay, bx, by = others
        cx, cy = C[self.vertex, 0], C[self.vertex, 1]
        ux, uy, vx, vy = ax - cx, ay - cy, bx - cx, by - cy
        wx, wy = bx - ax, by - ay
        l0, l1, l2 = ux * ux + uy * uy, vx * vx + vy * vy, wx * wx + wy * wy
        area2 = ux * vy - uy * vx
        shortest = np.minimum(np.minimum(l0, l1), l2)
        longest = np.maximum(np.maximum(l0, l1), l2)
        with np.errstate(divide="ignore", invalid="ignore"):
            q = area2 * area2 * shortest / (l0 * l1 * l2)
        return self.minimum(np.where(area2 > 1e-10 * longest, q, 0.0))


def apex_mean(X: np.ndarray, F: np.ndarray, stars: Stars) -> np.ndarray:
    """For each vertex, the mean over its triangles of the point that would make the triangle
    equilateral on its opposite side: aims at well-shaped triangles next to a fixed boundary
    too, where the neighbours' mean pulls toward the boundary."""
    n = stars.n
    sums = np.zeros((n, 2))
    for c in range(3):
        v, a, b = F[:, c], F[:, (c + 1) % 3], F[:, (c + 2) % 3]
        apex = _apex(X[a], X[b])
        for k in range(2):
            sums[:, k] += np.bincount(v, apex[:, k], minlength=n)
    return sums / np.maximum(stars.count, 1)[:, None]


def _apex(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = b - a
    return (a + b) / 2 + _ROOT3_2 * np.stack([-d[:, 1], d[:, 0]], axis=1)


def worst_apex(X: np.ndarray, F: np.ndarray, stars: Stars) -> np.ndarray:
    """For each vertex, the point that makes its worst triangle equilateral."""
    q = meshops.quality(X, F)[stars.tri]
    order = np.lexsort((q, stars.vertex))
    first = order[stars.starts]
    out = X.copy()
    t, c = stars.tri[first], stars.corner[first]
    out[stars.vertex[first]] = _apex(X[F[t, (c + 1) % 3]], X[F[t, (c + 2) % 3]])
    return out


def neighbour_mean(X: np.ndarray, neighbours) -> np.ndarray:
    """The mean of each vertex's neighbours; neighbours: CSR (offsets, ids)."""
    offsets, nbrs = neighbours
    n = len(offsets) - 1
    degree = np.diff(offsets)
    owner = np.repeat(np.arange(n), degree)
    mean = np.stack([np.bincount(owner, X[nbrs, k], minlength=n) for k in range(2)], axis=1)
    return mean / np.maximum(degree, 1)[:, None]


def kept_moves(X: np.ndarray, proposal: np.ndarray, F: np.ndarray, stars: Stars, moved: np.ndarray,
               limit: np.ndarray) -> np.ndarray:
    """The vertices of ``moved`` whose move to ``proposal`` keeps every vertex's smallest
    triangle quality at least ``limit`` and every triangle upright: moves that break this
    are taken back until none does (at most 12 rounds, else none is kept)."""
    for _ in range(12):
        Y = np.where(moved[:, None], proposal, X)
        after = stars.minimum(meshops.quality(Y, F)[stars.tri])
        worse = moved & ((after < limit) | ~(after > 0))
        if not worse.any():
            return moved
        moved &= ~worse
    moved[:] = False
    return moved


def optimise(X: np.ndarray, F: np.ndarray, movable: np.ndarray, *, sweeps: int = 5, floor: float = np.inf,
             targets=()) -> np.ndarray:
    """Move each movable vertex to the best of several tries (part of the way toward the
    equilateral apexes' mean, its worst triangle's apex, its neighbours' mean and each of
    ``targets``) when that raises the smallest angle around it; see the module docstring for
    why nothing inverts. floor: a quality (squared sine) a vertex may fall to from above."""
    n = len(X)
    stars = Stars(F, n)
    neighbours = meshops.vertex_neighbours(F, n)
    X = X.copy()
    for _ in range(sweeps):
        before = stars.minimum(meshops.quality(X, F)[stars.tri])
        goals = [apex_mean(X, F, stars), worst_apex(X, F, stars), neighbour_mean(X, neighbours), *targets]
        best_q = before.copy()
        best = X.copy()
        others = stars.others(X)
        for goal in goals:
            for step in STEPS:
                C = X + step * (goal - X)
                q = stars.moved_quality(others, C)
                better = movable & (q > best_q * (1 + 1e-9))
                best_q = np.where(better, q, best_q)
                best[better] = C[better]
        moved = kept_moves(X, best, F, stars, movable & (best_q > before * (1 + 1e-9)), np.minimum(before, floor))
        if moved.sum() <= SETTLED * movable.sum():
            X = np.where(moved[:, None], best, X)
            break
        X = np.where(moved[:, None], best, X)
    return X


def mean_value_weights(X: np.ndarray, F: np.ndarray):
    """Floater's mean value weights of the mesh drawn at X: (rows i, columns j, w_ij > 0),
    w_ij = (tan(a/2) + tan(b/2)) / |x_i - x_j| over the angles a, b at i beside edge ij."""
    angles = geo.triangle_angles(X, F)
    rows, cols, values = [], [], []
    for c in range(3):
        i, j, k = F[:, c], F[:, (c + 1) % 3], F[:, (c + 2) % 3]
        half = np.tan(np.clip(angles[:, c], 1e-9, np.pi - 1e-9) / 2)
        for other in (j, k):
            rows.append(i)
            cols.append(other)
            values.append(half / np.maximum(np.hypot(*(X[other] - X[i]).T), 1e-300))
    return np.concatenate(rows), np.concatenate(cols), np.concatenate(values)


def harmonic(X: np.ndarray, F: np.ndarray, movable: np.ndarray, weights=None) -> np.ndarray:
    """Positions where each movable vertex is the weighted mean of its neighbours, the others
    fixed at X: a Tutte embedding's equations, with uniform weights or ``weights`` (rows,
    columns, values), e.g. :func:`mean_value_weights` of the other shape, which makes it a
    discrete harmonic map from that shape. In a non-convex shape it may fold, so it serves
    only as a target to move toward."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.linalg import spsolve

    n = len(X)
    if weights is None:
        E, _, _ = meshops.edge_table(F)
        weights = (np.concatenate([E[:, 0], E[:, 1]]), np.concatenate([E[:, 1], E[:, 0]]), np.ones(2 * len(E)))
    rows, cols, values = weights
    free = np.flatnonzero(movable)
    if len(free) == 0:
        return X.copy()
    index = np.full(n, -1)
    index[free] = np.arange(len(free))
    keep = index[rows] >= 0
    r, c, w = index[rows[keep]], cols[keep], values[keep]
    total = np.bincount(r, w, minlength=len(free))
    inside = index[c] >= 0
    L = coo_matrix(
        (np.concatenate([total, -w[inside]]),
         (np.concatenate([np.arange(len(free)), r[inside]]), np.concatenate([np.arange(len(free)), index[c[inside]]]))),
        shape=(len(free), len(free)),
    ).tocsc()  # fmt: skip
    b = np.stack([np.bincount(r[~inside], w[~inside] * X[c[~inside], k], minlength=len(free)) for k in range(2)],
                 axis=1)
    Y = X.copy()
    Y[free] = spsolve(L, b).reshape(len(free), 2)
    return Y


def smooth_toward(X: np.ndarray, F: np.ndarray, movable: np.ndarray, target: np.ndarray, *, steps: int = 6,
                  floor: float = np.inf) -> np.ndarray:
    """Move the movable vertices part of the way (STEPS[0]) toward ``target``, again and
    again, each move kept under the module's rule."""
    n = len(X)
    stars = Stars(F, n)
    X = X.copy()
    for _ in range(steps):
        before = np.minimum(stars.minimum(meshops.quality(X, F)[stars.tri]), floor)
        step = X + STEPS[0] * (target - X)
        moved = kept_moves(X, step, F, stars, movable.copy(), before)
        if not moved.any():
            break
        X = np.where(moved[:, None], step, X)
    return X
