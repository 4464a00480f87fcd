"""Vertex order: neighbours in space close in number, for the solvers that come after.

Subdivision numbers vertices level by level, scattered across the shape; a sparse direct
factorisation of the morph's matrix then fills in far more. Ordering the vertices along a
Hilbert curve (over the source) keeps neighbours near in number.
"""
from __future__ import annotations

import numpy as np

_BITS = 16


def hilbert_keys(X: np.ndarray) -> np.ndarray:
    """(n,) int64 positions of the points along a Hilbert curve over their bounding square."""
    lo = X.min(axis=0)
    side = max(float(np.ptp(X, axis=0).max()), 1e-300)
    cells = (X - lo) / side * (2**_BITS - 1)
    x, y = cells[:, 0].astype(np.int64), cells[:, 1].astype(np.int64)
    key = np.zeros(len(X), dtype=np.int64)
    s = 2 ** (_BITS - 1)
    while s > 0:
        rx, ry = (x & s) > 0, (y & s) > 0
        key += s * s * ((3 * rx) ^ ry)
        # Turn the quadrant so that the curve's pieces join up.
        turn = ~ry
        flip = turn & rx
        x, y = np.where(flip, s - 1 - x, x), np.where(flip, s - 1 - y, y)
        x, y = np.where(turn, y, x), np.where(turn, x, y)
        s //= 2
    return key


def reorder(F: np.ndarray, shapes: list, keep: int) -> tuple[np.ndarray, list, np.ndarray]:
    """Renumber the vertices from ``keep`` on along a Hilbert curve of the first shape (the
    first ``keep`` stay). Returns (F, shapes, new index of each old vertex)."""
    n = len(shapes[0])
    order = np.concatenate([np.arange(keep), keep + np.argsort(hilbert_keys(shapes[0][keep:]), kind="stable")])
    index = np.empty(n, dtype=np.int64)
    index[order] = np.arange(n)
    return index[F], [X[order] for X in shapes], index
