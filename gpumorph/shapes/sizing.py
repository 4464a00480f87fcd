"""Target edge lengths: how long an edge should be at a point of each shape, and how long an
edge is against that."""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

# Growth of the target edge length per unit distance from the boundary.
GRADING = 0.5


class Sizing:
    """Target edge length in one shape: ``interior`` far from the boundary, the boundary's own
    spacing at it, growing by GRADING per unit distance in between."""

    def __init__(self, X: np.ndarray, boundary_idx: np.ndarray, spacing: np.ndarray, interior: float):
        self.tree = cKDTree(X[boundary_idx])
        self.spacing = spacing
        self.interior = float(interior)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        d, k = self.tree.query(points)
        return np.minimum(self.interior, self.spacing[k] + GRADING * d)


def length_ratio(shapes, sizes, E: np.ndarray) -> np.ndarray:
    """Each edge's length over its target length, the geometric mean over the shapes: where
    the map squeezes, one shape's edges come out shorter and the other's longer than the
    target, and the mesh keeps the triangle count asked for."""
    log_ratio = np.zeros(len(E))
    for X, size in zip(shapes, sizes):
        length = np.hypot(*(X[E[:, 1]] - X[E[:, 0]]).T)
        log_ratio += np.log(np.maximum(length, 1e-300) / size((X[E[:, 0]] + X[E[:, 1]]) / 2))
    return np.exp(log_ratio / len(shapes))
