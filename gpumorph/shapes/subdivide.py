"""Uniform refinement: each triangle into four by its edge midpoints, in both shapes at once.

The four children of a triangle are similar to it (half its size) wherever it is drawn, so a
compatible pair stays valid and keeps its angles exactly, level after level; a boundary edge's
midpoint stays on the outline's polygon.
"""
from __future__ import annotations

import numpy as np

from gpumorph.shapes import meshops


def subdivide(F: np.ndarray, shapes: list, boundary: np.ndarray):
    """One level: returns (F (4m, 3), shapes with the midpoints appended, boundary flags, and
    for each new vertex its edge's ends (tail, head), running with the domain on the left on
    a boundary edge)."""
    n = len(boundary)
    E, T, C = meshops.edge_table(F)
    m = len(F)
    side = np.empty((m, 3), dtype=np.int64)  # side[t, c]: the edge opposite corner c
    side[T[:, 0], C[:, 0]] = np.arange(len(E))
    inner = T[:, 1] >= 0
    side[T[inner, 1], C[inner, 1]] = np.flatnonzero(inner)
    shapes = [np.concatenate([X, (X[E[:, 0]] + X[E[:, 1]]) / 2]) for X in shapes]
    boundary = np.concatenate([boundary, ~inner])
    v0, v1, v2 = F.T
    m0, m1, m2 = (n + side[:, k] for k in range(3))
    children = np.concatenate([
        np.stack([v0, m2, m1], axis=1),
        np.stack([v1, m0, m2], axis=1),
        np.stack([v2, m1, m0], axis=1),
        np.stack([m0, m1, m2], axis=1),
    ])  # fmt: skip
    t, c = T[:, 0], C[:, 0]
    return children, shapes, boundary, F[t, (c + 1) % 3], F[t, (c + 2) % 3]
