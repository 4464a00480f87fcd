"""Quality for a compatible triangulation: refine, flip and smooth it, valid in both shapes
after every step.

- Splits put a new vertex at the midpoint of an edge in both shapes (or inside a triangle at
  the same barycentric point), which cannot invert anything.
- Flips are made only where the quad is strictly convex in both shapes and the smallest angle
  of the two triangles, over both shapes, grows.
- Smoothing moves interior vertices in each shape on its own (a vertex has a position per
  shape); a move stands only if the smallest angle around the vertex does not shrink, so no
  triangle inverts and the smallest angle of the mesh never falls.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from gpumorph.shapes import geometry as geo
from gpumorph.shapes import meshops
from gpumorph.shapes import smoothing as sm

# An edge is split when it is longer than this times the target length at its midpoint.
SPLIT_RATIO = 1.4
# Growth of the target edge length per unit distance from the boundary.
GRADING = 0.5


@dataclass
class DrawnMesh:
    """One triangle list drawn in two shapes: F (m, 3), P and Q (n, 2), boundary (n,) bool."""

    F: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    boundary: np.ndarray

    @property
    def shapes(self):
        return [self.P, self.Q]

    def worst_angles(self) -> np.ndarray:
        return meshops.worst_quality(self.shapes, self.F)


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


def boundary_spacing(X: np.ndarray, F: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Mean length of the boundary edges at each boundary vertex idx."""
    E, T, _ = meshops.edge_table(F)
    B = E[T[:, 1] < 0]
    length = np.hypot(*(X[B[:, 1]] - X[B[:, 0]]).T)
    total = np.zeros(len(X))
    count = np.zeros(len(X))
    np.add.at(total, B.ravel(), np.repeat(length, 2))
    np.add.at(count, B.ravel(), 1)
    return total[idx] / np.maximum(count[idx], 1)


def length_ratio(shapes, sizes, E: np.ndarray) -> np.ndarray:
    """Each edge's length over its target length, the geometric mean over the shapes: where
    the map squeezes, one shape's edges come out shorter and the other's longer than the
    target, and the mesh keeps the triangle count asked for."""
    log_ratio = np.zeros(len(E))
    for X, size in zip(shapes, sizes):
        length = np.hypot(*(X[E[:, 1]] - X[E[:, 0]]).T)
        log_ratio += np.log(np.maximum(length, 1e-300) / size((X[E[:, 0]] + X[E[:, 1]]) / 2))
    return np.exp(log_ratio / len(shapes))


def split_long(mesh: DrawnMesh, sizes, rounds: int = 40) -> DrawnMesh:
    """Split edges longer than SPLIT_RATIO times their target length in either shape, the
    longest first, with flips after each round so that new edges stay short."""
    for _ in range(rounds):
        E, T, C = meshops.edge_table(mesh.F)
        gain = length_ratio(mesh.shapes, sizes, E) - SPLIT_RATIO
        chosen = meshops.independent(gain, [T[:, 0], T[:, 1]], len(mesh.F))
        if not chosen.any():
            break
        F, (P, Q), boundary = meshops.split_edges(mesh.F, mesh.shapes, mesh.boundary, E[chosen], T[chosen], C[chosen])
        F, _ = meshops.flip_pass(F, [P, Q], rounds=8)
        mesh = DrawnMesh(F, P, Q, boundary)
    return mesh


def split_bad(mesh: DrawnMesh, goal: float, corner_limit: np.ndarray) -> tuple[DrawnMesh, int]:
    """Split the longest edge (in the shape where the triangle is worse) of each triangle whose
    smallest angle is below ``goal`` radians, unless that angle sits at a boundary vertex
    whose own angle there (corner_limit, per vertex: the boundary angle / 2, or inf) is
    already below the goal: the outline, not the mesh, limits those."""
    F = mesh.F
    angles = [geo.triangle_angles(X, F) for X in mesh.shapes]
    worst_shape = np.argmin(np.stack([a.min(axis=1) for a in angles]), axis=0)
    A = np.where(worst_shape[:, None] == 0, angles[0], angles[1])
    corner = A.argmin(axis=1)
    value = A.min(axis=1)
    at = F[np.arange(len(F)), corner]
    bad = (value < goal) & (corner_limit[at] >= goal)
    if not bad.any():
        return mesh, 0
    # The longest edge of a triangle is opposite its largest angle.
    big = A.argmax(axis=1)
    a = F[np.arange(len(F)), (big + 1) % 3]
    b = F[np.arange(len(F)), (big + 2) % 3]
    E, T, C = meshops.edge_table(F)
    n = int(F.max()) + 1
    keys = E[:, 0] * n + E[:, 1]
    want = np.minimum(a, b)[bad] * n + np.maximum(a, b)[bad]
    rows = np.unique(np.searchsorted(keys, want))
    gain = np.zeros(len(E))
    gain[rows] = 1.0 + np.hypot(*(mesh.P[E[rows, 1]] - mesh.P[E[rows, 0]]).T)
    chosen = meshops.independent(gain, [T[:, 0], T[:, 1]], len(F))
    F, (P, Q), boundary = meshops.split_edges(F, mesh.shapes, mesh.boundary, E[chosen], T[chosen], C[chosen])
    return DrawnMesh(F, P, Q, boundary), int(chosen.sum())


def improve(mesh: DrawnMesh, sizes, *, goal: float, corner_limit: np.ndarray, rounds: int = 3) -> DrawnMesh:
    """Refine to the target sizes, then alternate collapses, flips and vertex moves in each
    shape: toward the harmonic map from the other shape, then local max-min moves
    (gpumorph.shapes.smoothing)."""
    from gpumorph.shapes.collapse import collapse_short  # collapse builds on this module

    mesh = split_long(mesh, sizes)
    floor = np.sin(goal) ** 2
    for _ in range(rounds):
        F, (P, Q), boundary, _ = collapse_short(mesh.F, mesh.shapes, mesh.boundary, sizes, floor)
        F, _ = meshops.flip_pass(F, [P, Q])
        movable = ~boundary
        # Each shape moves toward the discrete harmonic map from the other (mean value weights
        # of the other): one map between them, not two unrelated layouts.
        P, Q = (sm.smooth_toward(X, F, movable, sm.harmonic(X, F, movable, sm.mean_value_weights(Y, F)), floor=floor)
                for X, Y in ((P, Q), (Q, P)))
        P, Q = (sm.optimise(X, F, movable, floor=floor) for X in (P, Q))
        F, _ = meshops.flip_pass(F, [P, Q])
        mesh = DrawnMesh(F, P, Q, boundary)
    return mesh
