"""Quality for a compatible triangulation: refine, flip and smooth it, valid in both shapes
after every step.

- Splits put a new vertex at the midpoint of an edge in both shapes, which cannot invert
  anything; collapses (gpumorph.shapes.collapse) remove crowded interior vertices.
- Flips are made only where the quad is strictly convex in both shapes and the smallest angle
  of the two triangles, over both shapes, grows.
- Smoothing (gpumorph.shapes.smoothing) moves interior vertices in each shape on its own (a
  vertex has a position per shape); a move stands only if the smallest angle around the
  vertex stays positive and does not shrink below a floor, so no triangle inverts.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gpumorph.shapes import meshops
from gpumorph.shapes import smoothing as sm
from gpumorph.shapes.collapse import collapse_short
from gpumorph.shapes.sizing import length_ratio

# An edge is split when it is longer than this times the target length at its midpoint.
SPLIT_RATIO = 1.4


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

    def worst_quality(self) -> np.ndarray:
        """(m,) the quality (meshops.quality) of each triangle in the worse shape."""
        return meshops.worst_quality(self.shapes, self.F)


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


def improve(mesh: DrawnMesh, sizes, *, floor_angle: float, rounds: int = 3, more: int = 5) -> DrawnMesh:
    """Refine to the target sizes, then alternate collapses, flips and vertex moves in each
    shape: toward the harmonic map from the other shape, then local max-min moves
    (gpumorph.shapes.smoothing). After ``rounds`` rounds, up to ``more`` rounds follow while
    the smallest angle is under the floor and still growing."""
    mesh = split_long(mesh, sizes)
    floor = np.sin(floor_angle) ** 2
    worst = 0.0
    for done in range(rounds + more):
        if done >= rounds:
            now = float(mesh.worst_quality().min())
            if now >= floor or now < worst * 1.05:
                break
            worst = now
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
