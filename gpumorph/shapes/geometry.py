"""Planar predicates on numpy arrays: signed areas, segment crossings, rings, triangle angles.

Tolerances are relative: a cross product counts as zero when it is below ``EPS`` times the
squared lengths involved, so the tests mean the same in pixels, SVG units or metres.
"""
from __future__ import annotations

import numpy as np

# Relative size below which a cross product is treated as zero (collinear up to rounding).
EPS = 1e-12
# Pairs of segments tested at once in the all-pairs crossing search (bounds temporary memory).
_PAIR_BLOCK = 4_000_000


def cross(u: np.ndarray, w: np.ndarray) -> np.ndarray:
    """z of the cross product of (..., 2) vectors."""
    return u[..., 0] * w[..., 1] - u[..., 1] * w[..., 0]


def ring_area(X: np.ndarray) -> float:
    """Signed area of the closed ring X (n, 2): positive when counter-clockwise."""
    x, y = X[:, 0], X[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def ring_centroid(X: np.ndarray) -> np.ndarray:
    """Area centroid of a simple closed ring (n, 2)."""
    nxt = np.roll(X, -1, axis=0)
    c = cross(X, nxt)
    area = c.sum() / 2.0
    if abs(area) < EPS * max(1.0, float(np.ptp(X, axis=0).max()) ** 2):
        return X.mean(axis=0)
    return ((X + nxt) * c[:, None]).sum(axis=0) / (6.0 * area)


def ring_lengths(X: np.ndarray) -> np.ndarray:
    """Length of each edge X[i] -> X[i+1] of the closed ring (the last edge closes it)."""
    return np.hypot(*(np.roll(X, -1, axis=0) - X).T)


def scale_of(*arrays: np.ndarray) -> float:
    """A length for relative tolerances: the largest bounding-box side of the points."""
    points = np.concatenate([np.asarray(a, dtype=float).reshape(-1, 2) for a in arrays])
    return max(float(np.ptp(points, axis=0).max()), 1e-300)


def points_in_ring(points: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Even-odd test of points (k, 2) against the closed ring X (n, 2); points on an edge may
    go either way."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    inside = np.zeros(len(points), dtype=bool)
    a, b = X, np.roll(X, -1, axis=0)
    block = max(1, _PAIR_BLOCK // max(1, len(X)))
    for s in range(0, len(points), block):
        px, py = points[s : s + block, 0:1], points[s : s + block, 1:2]
        straddle = (a[:, 1] > py) != (b[:, 1] > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = a[:, 0] + (py - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
        inside[s : s + block] = (straddle & (px < x_at)).sum(axis=1) % 2 == 1
    return inside


def segments_cross(a0, a1, b0, b1, tol: float) -> np.ndarray:
    """Whether segments a0-a1 and b0-b1 (arrays of (k, 2)) share a point, touching included;
    tol is the absolute size below which a cross product is zero."""
    da, db = a1 - a0, b1 - b0
    o1 = cross(da, b0 - a0)
    o2 = cross(da, b1 - a0)
    o3 = cross(db, a0 - b0)
    o4 = cross(db, a1 - b0)
    s1, s2, s3, s4 = (np.where(np.abs(o) <= tol, 0, np.sign(o)) for o in (o1, o2, o3, o4))
    proper = (s1 * s2 < 0) & (s3 * s4 < 0)

    def on(p, q0, q1, s):
        lo, hi = np.minimum(q0, q1), np.maximum(q0, q1)
        return (s == 0) & (p >= lo - tol).all(axis=-1) & (p <= hi + tol).all(axis=-1)

    touch = on(b0, a0, a1, s1) | on(b1, a0, a1, s2) | on(a0, b0, b1, s3) | on(a1, b0, b1, s4)
    return proper | touch


def crossing_pairs(a0, a1, b0, b1, tol: float, same=False) -> np.ndarray:
    """Index pairs (i, j) such that segment i of set a and segment j of set b share a point.

    With ``same`` (a and b the same closed ring's edges, in order) a segment is not tested
    against itself or its two neighbours, which share an end point by construction.
    Returns (k, 2) int64.
    """
    a0, a1, b0, b1 = (np.asarray(v, dtype=float) for v in (a0, a1, b0, b1))
    na, nb = len(a0), len(b0)
    lo_b, hi_b = np.minimum(b0, b1) - tol, np.maximum(b0, b1) + tol
    lo_a, hi_a = np.minimum(a0, a1), np.maximum(a0, a1)
    found = []
    block = max(1, _PAIR_BLOCK // max(1, nb))
    for s in range(0, na, block):
        e = min(na, s + block)
        overlap = (
            (lo_a[s:e, None, 0] <= hi_b[None, :, 0]) & (hi_a[s:e, None, 0] >= lo_b[None, :, 0])
            & (lo_a[s:e, None, 1] <= hi_b[None, :, 1]) & (hi_a[s:e, None, 1] >= lo_b[None, :, 1])
        )  # fmt: skip
        i, j = np.nonzero(overlap)
        i = i + s
        if same:
            gap = np.abs(i - j)
            keep = (gap > 1) & (gap < na - 1)
            i, j = i[keep], j[keep]
        hit = segments_cross(a0[i], a1[i], b0[j], b1[j], tol)
        found.append(np.stack([i[hit], j[hit]], axis=1))
    return np.concatenate(found) if found else np.zeros((0, 2), dtype=np.int64)


def ring_self_crossings(X: np.ndarray) -> np.ndarray:
    """Pairs (i, j), i < j, of edges of the closed ring X that meet where they should not."""
    b = np.roll(X, -1, axis=0)
    tol = EPS * scale_of(X) ** 2
    pairs = crossing_pairs(X, b, X, b, tol, same=True)
    return pairs[pairs[:, 0] < pairs[:, 1]]


def rings_cross(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Pairs (i, j) of edge i of ring X and edge j of ring Y that share a point."""
    tol = EPS * scale_of(X, Y) ** 2
    return crossing_pairs(X, np.roll(X, -1, axis=0), Y, np.roll(Y, -1, axis=0), tol)


def _sides(X: np.ndarray, F: np.ndarray):
    """Side vectors of each triangle, (dx, dy) from corner k to corner k + 1, as 1-d arrays."""
    x, y = X[:, 0], X[:, 1]
    xs = [x[F[:, k]] for k in range(3)]
    ys = [y[F[:, k]] for k in range(3)]
    return [(xs[(k + 1) % 3] - xs[k], ys[(k + 1) % 3] - ys[k]) for k in range(3)]


def doubled_areas(X: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Twice the signed area of each triangle F (m, 3) over vertices X (n, 2)."""
    x, y = X[:, 0], X[:, 1]
    ax, ay = x[F[:, 0]], y[F[:, 0]]
    return (x[F[:, 1]] - ax) * (y[F[:, 2]] - ay) - (y[F[:, 1]] - ay) * (x[F[:, 2]] - ax)


def triangle_angles(X: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(m, 3) interior angle at each corner of each triangle, in radians; triangles whose
    signed area is <= 0 get angles of 0 (so that they count as the worst possible)."""
    sides = _sides(X, F)
    out = np.empty((len(F), 3))
    for k in range(3):
        (ex, ey), (px, py) = sides[k], sides[(k - 1) % 3]
        # From corner k along side k, and back along side k - 1.
        out[:, k] = np.arctan2(ex * -py - ey * -px, ex * -px + ey * -py)
    area = doubled_areas(X, F)
    return np.where(area[:, None] > 0, np.maximum(out, 0.0), 0.0)


def min_angles(X: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(m,) the smallest angle of each triangle, radians (0 for non-positive triangles)."""
    return triangle_angles(X, F).min(axis=1)


def positive(X: np.ndarray, F: np.ndarray, ratio: float = 1e-10) -> np.ndarray:
    """(m,) True where a triangle's doubled area exceeds ``ratio`` times its longest squared
    edge: strictly positive with a margin well above rounding."""
    longest = np.maximum.reduce([ex * ex + ey * ey for ex, ey in _sides(X, F)])
    return doubled_areas(X, F) > ratio * longest
