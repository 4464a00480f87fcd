"""The one validator of a mesh pair: every failure is a MeshError that names the culprit."""
from __future__ import annotations

import numpy as np

from gpumorph.errors import MeshError
from gpumorph.mesh.arrays import SCALE_RULE, as_points, as_triangles, column_bounds, scale_problem
from gpumorph.mesh.embedding import DEGENERATE_RATIO, check_embedding
from gpumorph.mesh.halfedges import HalfEdges, is_local

# Up to this many vertices a triangle's sorted corners (i, j, k) fit one int64 key, (i n + j) n + k.
_ONE_KEY_VERTICES = 2_000_000


def validate_pair(source, target, triangles):
    """Check and normalise one pair; returns (P, Q, F, notes, inverted, halves). See MeshPair.
    halves: the HalfEdges of F that the checks sorted (the dual graph reuses them), or None
    where F was flipped after they were built."""
    P = as_points(source, "source")
    Q = as_points(target, "target")
    F = as_triangles(triangles)
    n, m = len(P), len(F)
    if len(Q) != n:
        raise MeshError(f"the source has {n} vertices but the target has {len(Q)}")
    if n == 0:
        raise MeshError("the mesh has no vertices")
    for X, which in ((P, "source"), (Q, "target")):
        if np.isfinite(X).all():
            continue
        bad = ~np.isfinite(X).all(axis=1)
        if bad.any():
            v = int(np.argmax(bad))
            raise MeshError(
                f"{which} vertex {v} is not finite: ({float(X[v, 0])!r}, {float(X[v, 1])!r}) "
                f"({int(bad.sum())} such vertices in the {which})"
            )
    for X, which in ((P, "source"), (Q, "target")):
        problem = scale_problem(X, f"the {which}")
        if problem:
            raise MeshError(f"{problem}; {SCALE_RULE}: rescale the mesh")

    # Indices are compared in the caller's integer type, so huge uint64 values cannot wrap.
    out = (F < 0) | (F >= n)
    if out.any():
        t, corner = divmod(int(np.argmax(out)), 3)
        raise MeshError(
            f"triangle {t} has vertex index {int(F[t, corner])}, out of range for {n} vertices "
            f"(valid: 0 to {n - 1})"
        )
    F = np.array(F, dtype=np.int64, order="C")

    _refuse_triangles((F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0]),
                      lambda t: f"triangle {t} is degenerate: it repeats a vertex {tuple(F[t].tolist())}")

    same = _repeated_triangles(F, n)
    if same is not None:
        k, order, count = same
        a, b = sorted((int(order[k]), int(order[k + 1])))
        raise MeshError(
            f"triangles {a} and {b} are the same triangle (vertices {tuple(sorted(F[a].tolist()))}) "
            f"({count} repeated triangles)"
        )

    # Areas of coordinates scaled by a power of two into [-1, 1]: exact, and free of overflow
    # and underflow at any scale (1e154 would overflow the products, 1e-170 underflow them).
    Ps, Qs = unit_scaled(P), unit_scaled(Q)
    a, b, c = Ps[F[:, 0]], Ps[F[:, 1]], Ps[F[:, 2]]
    area2 = _cross(b - a, c - a)
    longest2 = np.maximum.reduce([_norm2(b - a), _norm2(c - b), _norm2(a - c)])
    _refuse_triangles(np.abs(area2) <= DEGENERATE_RATIO * longest2,
                      lambda t: f"triangle {t} has zero area in the source (vertices {tuple(F[t].tolist())})")

    halves = HalfEdges(F, n)
    halves.check_manifold()

    notes: list[str] = []
    clockwise = area2 < 0
    n_cw = int(clockwise.sum())
    if n_cw == m:
        F = np.ascontiguousarray(F[:, [0, 2, 1]])
        notes.append(
            f"all {m} source triangles were clockwise; they were flipped to counter-clockwise "
            f"(columns 1 and 2 swapped)"
        )
    elif n_cw:
        minority = clockwise if n_cw <= m - n_cw else ~clockwise
        t = int(np.argmax(minority))
        odd = "clockwise" if clockwise[t] else "counter-clockwise"
        raise MeshError(
            f"inconsistent orientation in the source: {m - n_cw} triangles are counter-clockwise "
            f"and {n_cw} clockwise (e.g. triangle {t} is {odd})"
        )
    # Flipping every triangle reverses every half-edge: same-direction pairs stay so.
    halves.check_directions(reversed_=n_cw == m)

    used = np.bincount(F.ravel(), minlength=n) > 0
    if not used.all():
        v = int(np.argmin(used))
        count = n - int(used.sum())
        raise MeshError(f"vertex {v} is used by no triangle ({count} unused vertices of {n})")
    check_embedding(Ps, F, halves, n_cw == m, np.abs(area2))

    inverted = np.flatnonzero(doubled_signed_areas(Qs, F) <= 0).astype(np.int64)
    if len(inverted):
        notes.append(
            f"{len(inverted)} of {m} triangles are inverted or degenerate in the target "
            f"(signed area <= 0), e.g. triangle {int(inverted[0])}"
        )
    return P, Q, F, notes, inverted, (None if n_cw == m else halves)


def _refuse_triangles(bad: np.ndarray, describe) -> None:
    """MeshError for the first triangle of ``bad``: ``describe(t)`` and the count of such triangles."""
    if bad.any():
        raise MeshError(f"{describe(int(np.argmax(bad)))} ({int(bad.sum())} such triangles)")


def _repeated_triangles(F: np.ndarray, n: int):
    """None, or (k, order, count): rows order[k] and order[k + 1] of F (m, 3) are the first two
    equal triangles in the order of their sorted corners; ``count`` repeats in all."""
    a, b, c = np.ascontiguousarray(F.T)
    lo, hi = np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)
    mid = a + b + c - lo - hi
    if n <= _ONE_KEY_VERTICES:
        key = (lo * n + mid) * n + hi
        # Whether any triangle repeats, from a fast sort of the keys (timsort where the
        # triangles come in order: 0.005-0.03 s at 1M against 0.07); the order only if so.
        ordered = np.sort(key, kind="stable" if is_local(lo, n) else "quicksort")
        if not (ordered[1:] == ordered[:-1]).any():
            return None
        order = np.argsort(key, kind="stable")
        key = key[order]
        same = key[1:] == key[:-1]
    else:
        order = np.lexsort((hi, mid, lo))
        after, before = order[1:], order[:-1]
        same = (lo[after] == lo[before]) & (mid[after] == mid[before]) & (hi[after] == hi[before])
        if not same.any():
            return None
    return int(np.argmax(same)), order, int(same.sum())


def doubled_signed_areas(X: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(m,) twice the signed area of each triangle of F (m, 3) over the points X (n, 2)."""
    a = X[F[:, 0]]
    return _cross(X[F[:, 1]] - a, X[F[:, 2]] - a)


def unit_scaled(X: np.ndarray) -> np.ndarray:
    """X (n, 2) times the power of two that brings its largest magnitude into [0.5, 1)."""
    largest = float(np.abs(X).max()) if X.size else 0.0
    if largest == 0.0:
        return X
    return np.ldexp(X, -int(np.frexp(largest)[1]))


def bbox_diagonal(X: np.ndarray) -> float:
    """The diagonal of the bounding box of the points X (n, 2)."""
    lo, hi = column_bounds(X)
    return float(np.hypot(*(hi - lo)))


def _cross(u: np.ndarray, w: np.ndarray) -> np.ndarray:
    return u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]


def _norm2(d: np.ndarray) -> np.ndarray:
    return d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]
