"""Compatible triangle mesh pairs: validation at the boundary, readers and writers.

(Minimal first version; validation and file formats are being filled in.)
"""
from __future__ import annotations

import numpy as np


class MeshError(ValueError):
    """A mesh pair that cannot be morphed; the message names the culprit."""


class MeshPair:
    """Two planar vertex sets over one triangulation.

    source: (n, 2) float64, target: (n, 2) float64, triangles: (m, 3) int64, counter-clockwise
    in the source.
    """

    def __init__(self, source, target, triangles, *, name: str | None = None):
        self.source = np.ascontiguousarray(source, dtype=np.float64)
        self.target = np.ascontiguousarray(target, dtype=np.float64)
        self.triangles = np.ascontiguousarray(triangles, dtype=np.int64)
        self.name = name
        self.notes: list[str] = []
        P, Q, F = self.source, self.target, self.triangles
        area = _signed_areas(P, F)
        if np.all(area < 0):
            self.triangles = F = F[:, [0, 2, 1]].copy()
            self.notes.append("source triangles were clockwise; their orientation was flipped")
        self.inverted = np.flatnonzero(_signed_areas(Q, F) <= 0)

    @property
    def n_vertices(self) -> int:
        return len(self.source)

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)


def _signed_areas(X: np.ndarray, F: np.ndarray) -> np.ndarray:
    a, b, c = X[F[:, 0]], X[F[:, 1]], X[F[:, 2]]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
