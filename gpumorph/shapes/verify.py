"""The final check of a compatible pair built from outlines: nothing is returned unless it holds.

It holds when, in both shapes, every triangle has positive area (with a margin far above
rounding), the boundary edges run through the resampled outline points ring by ring in order
(points added on a boundary edge lie on the outline's segment between two of them), and the
triangles' areas add up to the outline's area. Positive triangles whose boundary wraps once
round the outline and whose areas sum to its area cover it exactly once: a valid embedding.
"""
from __future__ import annotations

import numpy as np

from gpumorph.mesh import MeshError
from gpumorph.shapes import geometry as geo
from gpumorph.shapes import meshops

# Smallest doubled area, relative to the longest edge squared, that counts as positive
# (the mesh's own degeneracy test uses 1e-12).
POSITIVE_RATIO = 1e-9
# Relative mismatch allowed between the summed triangle areas and the outline's area.
AREA_TOLERANCE = 1e-7


def ring_angles(X: np.ndarray) -> np.ndarray:
    """Interior angle of the polygon at each point of the ring X (domain on the left)."""
    a = np.roll(X, 1, axis=0) - X
    b = np.roll(X, -1, axis=0) - X
    return np.arctan2(geo.cross(b, a), (a * b).sum(axis=1)) % (2 * np.pi)


def check_compatible(P: np.ndarray, Q: np.ndarray, F: np.ndarray, rings_p: list, rings_q: list) -> dict:
    """Raise MeshError unless (P, Q, F) is valid in both shapes with the rings as its boundary
    (ring vertices numbered first, ring after ring). Returns the smallest angle (degrees) and
    the boundary vertex count of each shape."""
    for X, which in ((P, "source"), (Q, "target")):
        ok = geo.positive(X, F, POSITIVE_RATIO)
        if not ok.all():
            t = int(np.argmin(ok))
            raise MeshError(
                f"internal error: triangle {t} is degenerate or inverted in the {which} "
                f"({int((~ok).sum())} such); the pair is not returned"
            )
    _check_boundary(P, Q, F, rings_p, rings_q)
    for X, rings, which in ((P, rings_p, "source"), (Q, rings_q, "target")):
        total = geo.doubled_areas(X, F).sum() / 2
        expected = sum(geo.ring_area(r) for r in rings)
        if abs(total - expected) > AREA_TOLERANCE * abs(expected):
            raise MeshError(
                f"internal error: the triangles cover {total:.9g} in the {which} but the outline "
                f"encloses {expected:.9g}; the pair is not returned"
            )
    return {
        "min_angle_source": float(np.degrees(geo.min_angles(P, F).min())),
        "min_angle_target": float(np.degrees(geo.min_angles(Q, F).min())),
    }


def _check_boundary(P, Q, F, rings_p, rings_q) -> None:
    E, T, C = meshops.edge_table(F)
    out = T[:, 1] < 0
    t, c = T[out, 0], C[out, 0]
    # Along a boundary edge in its triangle's order: the domain is on the left.
    tail, head = F[t, (c + 1) % 3], F[t, (c + 2) % 3]
    succ = np.full(len(P), -1, dtype=np.int64)
    if (np.bincount(tail, minlength=len(P)) > 1).any():
        raise MeshError("internal error: a vertex has two boundary edges leaving it (a pinched boundary)")
    succ[tail] = head
    counts = [len(r) for r in rings_p]
    offsets = np.concatenate([[0], np.cumsum(counts)])
    n_ring = offsets[-1]
    scale = geo.scale_of(P, Q)
    walked = 0
    for r in range(len(counts)):
        for i in range(counts[r]):
            v = offsets[r] + i
            w = offsets[r] + (i + 1) % counts[r]
            k = succ[v]
            steps = 0
            while k >= n_ring and steps <= len(P):
                for X in (P, Q):
                    if abs(geo.cross(X[w] - X[v], X[k] - X[v])) > 1e-9 * scale * scale:
                        raise MeshError(f"internal error: boundary vertex {k} is off the outline")
                k = succ[k]
                steps += 1
            walked += steps + 1
            if k != w:
                raise MeshError(
                    f"internal error: the boundary does not run from outline point {v} to {w} "
                    f"(it reaches {k}); the pair is not returned"
                )
    for X, rings in ((P, rings_p), (Q, rings_q)):
        ring_points = np.concatenate(rings)
        if not np.array_equal(X[:n_ring], ring_points):
            raise MeshError("internal error: an outline point moved; the pair is not returned")
    if walked != int(out.sum()):
        raise MeshError(
            f"internal error: {int(out.sum()) - walked} boundary edges are not on the outline; "
            f"the pair is not returned"
        )
