"""The mesh's boundary as curves: which outline point each boundary vertex stands for, and
moving the vertices that lie on a chord onto the outline itself.

Every boundary vertex carries a parameter per shape: the arc-length fraction of its point on
its ring's curve (the outline as read). Ring vertices have theirs from the resampling; a
vertex added on a boundary edge gets the fraction halfway (forward) between its edge's ends.
Snapping moves such a vertex from the chord to the curve point of its parameter, in each
shape on its own, when its triangles stay positive and nearly as good as the coarse mesh (SNAP_KEEP):
the outline gains detail as the mesh is refined, and nothing becomes invalid.
"""
from __future__ import annotations

import numpy as np

from gpumorph.shapes import geometry as geo
from gpumorph.shapes import meshops
from gpumorph.shapes.correspond import sample_ring
from gpumorph.shapes.smoothing import Stars

# A snap may lower the quality around a vertex (squared sine of the smallest angle) to this
# fraction of a floor fixed for the whole refinement, no further: fixed, so that snaps level
# after level cannot compound.
SNAP_KEEP = 0.9


def successors(F: np.ndarray, n: int):
    """(succ (n,), -1 off the boundary; the directed boundary edges as (tail, head)): each
    boundary edge runs with the domain on its left."""
    E, T, C = meshops.edge_table(F)
    out = T[:, 1] < 0
    t, c = T[out, 0], C[out, 0]
    tail, head = F[t, (c + 1) % 3], F[t, (c + 2) % 3]
    succ = np.full(n, -1, dtype=np.int64)
    succ[tail] = head
    return succ, tail, head


class BoundaryParams:
    """The boundary vertices (sorted ids), their ring and their parameter in each shape."""

    def __init__(self, ids: np.ndarray, ring: np.ndarray, params: list):
        self.ids, self.ring, self.params = ids, ring, params

    @classmethod
    def from_rings(cls, F, P, n_vertices: int, ring_offsets: np.ndarray, ring_params: list) -> "BoundaryParams":
        """Walk the boundary from each ring point to the next; the points between (on the
        chord, at the same fractions in both shapes) get fractions of the chord's parameter
        range."""
        succ, tail, _ = successors(F, n_vertices)
        n_ring = int(ring_offsets[-1])
        ring = np.full(n_vertices, -1, dtype=np.int64)
        params = [np.full(n_vertices, np.nan) for _ in ring_params]
        for r in range(len(ring_offsets) - 1):
            ring[ring_offsets[r] : ring_offsets[r + 1]] = r
            for k, values in enumerate(ring_params):
                params[k][ring_offsets[r] : ring_offsets[r + 1]] = values[r]
        for v in range(n_ring):
            chain = []
            w = succ[v]
            while 0 <= w and w >= n_ring:
                chain.append(w)
                w = succ[w]
            if not chain or w < 0:
                continue
            points = np.concatenate([P[[v]], P[chain], P[[w]]])
            length = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
            fraction = length[1:-1] / length[-1]
            ring[chain] = ring[v]
            for values in params:
                gap = (values[w] - values[v]) % 1.0
                values[chain] = (values[v] + fraction * gap) % 1.0
        ids = np.unique(np.concatenate([np.arange(n_ring), tail]))
        return cls(ids, ring[ids], [values[ids] for values in params])

    def lookup(self, vertices: np.ndarray) -> np.ndarray:
        """Positions of boundary vertices in ``ids``."""
        return np.searchsorted(self.ids, vertices)

    def extend(self, new_ids: np.ndarray, tails: np.ndarray, heads: np.ndarray) -> "BoundaryParams":
        """Add boundary vertices new_ids (above every id so far) at the midpoints of the
        boundary edges tail -> head."""
        a, b = self.lookup(tails), self.lookup(heads)
        params = []
        for values in self.params:
            gap = (values[b] - values[a]) % 1.0
            params.append(np.concatenate([values, (values[a] + gap / 2) % 1.0]))
        return BoundaryParams(np.concatenate([self.ids, new_ids]), np.concatenate([self.ring, self.ring[a]]), params)

    def dense(self, n: int) -> list:
        """Per shape, (n,) parameters with NaN off the boundary."""
        out = []
        for values in self.params:
            full = np.full(n, np.nan)
            full[self.ids] = values
            out.append(full)
        return out


def snap(F: np.ndarray, shapes: list, params: BoundaryParams, curves: list, vertices: np.ndarray,
         floor: float, area_cap: float | None = None) -> tuple:
    """Move boundary ``vertices`` onto their curves where that stays valid (module
    docstring). curves: [source rings, target rings] as read. floor: per shape, a quality
    (squared sine of an angle); a snap keeps the quality around the vertex above SNAP_KEEP *
    floor, or what it was if that was less. area_cap: no source triangle may grow past this area.
    Returns (shapes, snapped count per shape)."""
    if len(vertices) == 0:
        return shapes, [0] * len(shapes)
    n = len(shapes[0])
    flag = np.zeros(n, dtype=bool)
    flag[vertices] = True
    near = np.flatnonzero(flag[F].any(axis=1))
    G = F[near]
    stars = Stars(G, n)
    at = params.lookup(vertices)
    ring = params.ring[at]
    out, counts = [], []
    for k, (X, values, rings, least) in enumerate(zip(shapes, params.params, curves, floor)):
        goal = X.copy()
        for r in np.unique(ring):
            on = ring == r
            goal[vertices[on]] = sample_ring(rings[r], values[at[on]])
        before = np.minimum(stars.minimum(meshops.quality(X, G)[stars.tri]), SNAP_KEEP * least)
        moved = flag.copy()
        for _ in range(12):
            Y = np.where(moved[:, None], goal, X)
            after = stars.minimum(meshops.quality(Y, G)[stars.tri])
            worse = after < before
            if k == 0 and area_cap is not None:
                area = geo.doubled_areas(Y, G) / 2
                worse |= -stars.minimum(-area[stars.tri]) > area_cap
            worse = moved & (worse | ~(after > 0))
            if not worse.any():
                break
            moved &= ~worse
        else:
            moved[:] = False
        out.append(np.where(moved[:, None], goal, X))
        counts.append(int(moved.sum()))
    return out, counts
