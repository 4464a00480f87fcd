"""The final check of a compatible pair built from outlines: nothing is returned unless it holds.

In each shape:
1. every triangle has positive area, with a margin far above rounding;
2. the triangles around every interior vertex wind round it exactly once, and those at a
   boundary vertex fill its angle exactly once (they never cross the ray that leaves it
   outward): the mesh is locally one-to-one;
3. the boundary edges run through the resampled outline points ring by ring, in order, the
   points between them in increasing arc-length order, and the outline points are where the
   resampling put them (landmarks exactly);
4. the boundary polygon does not cross itself.
A locally one-to-one triangulation of a disc (or a disc with holes) whose boundary maps
one-to-one onto simple closed curves covers the region inside them exactly once.
"""
from __future__ import annotations

import numpy as np

from gpumorph.mesh import MeshError
from gpumorph.shapes import geometry as geo
from gpumorph.shapes import meshops
from gpumorph.shapes.boundary import successors

# Smallest doubled area, relative to the longest edge squared, that counts as positive
# (the mesh's own degeneracy test uses 1e-12).
POSITIVE_RATIO = 1e-9


def _fail(what: str):
    raise MeshError(f"internal error: {what}; the pair is not returned")


def check_compatible(P, Q, F, rings_p: list, rings_q: list, params) -> dict:
    """Raise MeshError unless (P, Q, F) is valid in both shapes with the rings as its boundary
    (ring vertices numbered first, ring after ring); params: the boundary parameters
    (gpumorph.shapes.boundary.BoundaryParams). Returns the smallest angle in each shape."""
    n = len(P)
    succ, tail, head = successors(F, n)
    if (np.bincount(tail, minlength=n) > 1).any():
        _fail("a vertex has two boundary edges leaving it (a pinched boundary)")
    on_boundary = np.zeros(n, dtype=bool)
    on_boundary[tail] = True
    result = {}
    for X, which in ((P, "source"), (Q, "target")):
        q = meshops.quality(X, F, POSITIVE_RATIO)
        if not (q > 0).all():
            _fail(f"triangle {int(np.argmin(q))} is degenerate or inverted in the {which} ({int((q <= 0).sum())} such)")
        _check_winding(X, F, succ, on_boundary, which)
        _check_simple(X, tail, head, which)
        result[f"min_angle_{which}"] = float(np.degrees(np.arcsin(np.sqrt(min(1.0, q.min())))))
    _check_order(succ, rings_p, params.dense(n), len(tail))
    for X, rings in ((P, rings_p), (Q, rings_q)):
        ring_points = np.concatenate(rings)
        if not np.array_equal(X[: len(ring_points)], ring_points):
            _fail("an outline point moved")
    return result


def _check_winding(X, F, succ, on_boundary, which):
    """Count, per vertex, the opposite sides of its triangles that cross a ray from it: +x
    for interior vertices (must be once), outward for boundary vertices (must be never).
    A positive triangle's far side crosses the ray's line on the ray's side exactly when it
    goes from below the line to above it."""
    n = len(X)
    y = X[:, 1]
    crossings = np.zeros(n, dtype=np.int64)
    for c in range(3):
        v, a, e = F[:, c], F[:, (c + 1) % 3], F[:, (c + 2) % 3]
        up = (y[a] <= y[v]) & (y[e] > y[v])
        crossings += np.bincount(v[up], minlength=n)
    bad = np.flatnonzero(~on_boundary & (crossings != 1))
    if len(bad):
        _fail(f"the triangles around vertex {int(bad[0])} do not wind once round it in the {which} ({len(bad)} such)")
    # Boundary vertices: the ray leaves through the angle outside the domain.
    b = np.flatnonzero(on_boundary)
    prev = np.full(n, -1, dtype=np.int64)
    prev[succ[b]] = b
    u = X[succ[b]] - X[b]
    w = X[prev[b]] - X[b]
    u /= np.hypot(*u.T)[:, None]
    angle = np.arctan2(geo.cross(u, w), (u * w).sum(axis=1)) % (2 * np.pi)
    half = angle / 2 + np.pi  # the inward bisector turned round
    direction = np.zeros((n, 2))
    direction[b] = np.stack([u[:, 0] * np.cos(half) - u[:, 1] * np.sin(half),
                             u[:, 0] * np.sin(half) + u[:, 1] * np.cos(half)], axis=1)
    rows = np.flatnonzero(on_boundary[F].any(axis=1))
    G = F[rows]
    crossings = np.zeros(n, dtype=np.int64)
    for c in range(3):
        v, a, e = G[:, c], G[:, (c + 1) % 3], G[:, (c + 2) % 3]
        keep = on_boundary[v]
        v, a, e = v[keep], a[keep], e[keep]
        dx, dy = direction[v, 0], direction[v, 1]
        ra, rb = X[a] - X[v], X[e] - X[v]
        a_across = -dy * ra[:, 0] + dx * ra[:, 1]
        b_across = -dy * rb[:, 0] + dx * rb[:, 1]
        crossings += np.bincount(v[(a_across <= 0) & (b_across > 0)], minlength=n)
    bad = np.flatnonzero(on_boundary & (crossings != 0))
    if len(bad):
        _fail(f"the triangles at boundary vertex {int(bad[0])} overlap themselves in the {which} ({len(bad)} such)")


def _check_order(succ, rings_p: list, params, n_edges: int):
    counts = [len(r) for r in rings_p]
    offsets = np.concatenate([[0], np.cumsum(counts)])
    n_ring = int(offsets[-1])
    walked = 0
    for r in range(len(counts)):
        for i in range(counts[r]):
            v = offsets[r] + i
            w = offsets[r] + (i + 1) % counts[r]
            chain = [v]
            k = succ[v]
            while n_ring <= k and len(chain) <= len(succ):
                chain.append(k)
                k = succ[k]
            chain.append(k)
            walked += len(chain) - 1
            if k != w:
                _fail(f"the boundary does not run from outline point {v} to {w} (it reaches {k})")
            for values in params:
                t = values[chain]
                steps = np.diff(t) % 1.0
                total = (t[-1] - t[0]) % 1.0 if counts[r] > 1 else 1.0
                if np.isnan(t).any() or (steps <= 0).any() or abs(steps.sum() - total) > 1e-9:
                    _fail(f"the boundary points between outline points {v} and {w} are out of order")
    if walked != n_edges:
        _fail(f"{n_edges - walked} boundary edges are not on the outline")


def _check_simple(X, tail, head, which):
    """No two boundary edges meet except consecutive ones at their common end: a uniform grid
    of cells as large as the longest edge, each edge tested against those in its cells."""
    a, b = X[tail], X[head]
    size = max(float(np.hypot(*(b - a).T).max()), 1e-300)
    lo = np.minimum(a, b).min(axis=0)
    cell_a = np.floor((np.minimum(a, b) - lo) / size).astype(np.int64)
    cell_b = np.floor((np.maximum(a, b) - lo) / size).astype(np.int64)
    width = int(cell_b[:, 0].max()) + 2
    edge_ids, cells = [], []
    for dx in (0, 1):
        for dy in (0, 1):
            cx, cy = cell_a[:, 0] + dx, cell_a[:, 1] + dy
            inside = (cx <= cell_b[:, 0]) & (cy <= cell_b[:, 1])
            edge_ids.append(np.flatnonzero(inside))
            cells.append((cy * width + cx)[inside])
    edge_ids, cells = np.concatenate(edge_ids), np.concatenate(cells)
    order = np.argsort(cells, kind="stable")
    edge_ids, cells = edge_ids[order], cells[order]
    starts = np.flatnonzero(np.r_[True, cells[1:] != cells[:-1]])
    sizes = np.diff(np.r_[starts, len(cells)])
    first, second = [], []
    for gap in range(1, int(sizes.max()) if len(sizes) else 1):
        has = sizes > gap
        for offset in range(int(sizes[has].max()) - gap if has.any() else 0):
            i = starts[has] + offset
            j = i + gap
            ok = j < starts[has] + sizes[has]
            first.append(edge_ids[i[ok]])
            second.append(edge_ids[j[ok]])
    if not first:
        return
    i, j = np.concatenate(first), np.concatenate(second)
    touching = (tail[i] == head[j]) | (head[i] == tail[j]) | (tail[i] == tail[j]) | (head[i] == head[j])
    i, j = i[~touching], j[~touching]
    tol = geo.EPS * geo.scale_of(X) ** 2
    hit = geo.segments_cross(a[i], b[i], a[j], b[j], tol)
    if hit.any():
        k = int(np.argmax(hit))
        _fail(f"boundary edges {int(i[k])} and {int(j[k])} cross in the {which}")
