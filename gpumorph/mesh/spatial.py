"""Candidate pairs for geometric tests, from grids instead of all pairs: boxes that may
intersect, and points that may lie in boxes. Vectorised numpy; results come in chunks so that
crowded input costs time, never a huge allocation.

Every pair whose boxes intersect is among the candidates (with some that are not, and some
repeated); the caller tests each candidate exactly.
"""
from __future__ import annotations

from collections.abc import Iterator

import numpy as np

# Candidate pairs per chunk: bounded memory (a few arrays of this many int64).
CHUNK = 1 << 21

# Grid levels span at most this factor between the finest cell and the whole extent: boxes
# smaller than the finest cell share it (more candidates, never missed pairs).
_FINEST = 2.0**-24

# Cell coordinates are below 2**26 (extent / finest cell, plus a margin): one int64 key each.
_ROW = np.int64(1 << 31)


def box_pairs(lo: np.ndarray, hi: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Chunks (i, j), i < j, of the boxes lo/hi (k, 2) that meet (closed boxes): every such
    pair at least once.

    Each box goes to the grid level whose cells are at least its size, so it meets at most
    2 x 2 cells there (3 x 3 with rounding); each box is looked up at its own and every coarser
    level, so a pair of boxes is found at the level of the larger.
    """
    k = len(lo)
    if k < 2:
        return
    size = (hi - lo).max(axis=1)
    origin = lo.min(axis=0)
    extent = float((hi.max(axis=0) - origin).max())
    if not extent > 0:
        yield _all_pairs(k)
        return
    positive = size[size > 0]
    base = max(float(positive.min()) if len(positive) else extent, extent * _FINEST)
    level = np.ceil(np.log2(np.maximum(size, base) / base)).astype(np.int64)
    level += base * np.exp2(level) < size  # rounding in log2
    for L in np.unique(level):
        cell = base * 2.0 ** int(L)
        keys, ids = _box_cells(lo, hi, np.flatnonzero(level == L), origin, cell)
        order = np.argsort(keys)
        keys, ids = keys[order], ids[order]
        # Boxes of this level sharing a cell: each with those after it in the cell's run.
        after = np.arange(1, len(keys) + 1)
        for rows, found in _matches(after, np.searchsorted(keys, keys, "right")):
            yield _meeting(lo, hi, ids[rows], ids[found], k)
        finer = np.flatnonzero(level < L)
        if len(finer):
            q_keys, q_ids = _box_cells(lo, hi, finer, origin, cell)
            for rows, found in _matches(np.searchsorted(keys, q_keys, "left"),
                                        np.searchsorted(keys, q_keys, "right")):
                yield _meeting(lo, hi, q_ids[rows], ids[found], k)


def _meeting(lo, hi, i, j, k):
    """The pairs (i, j) whose boxes meet (closed), as (min, max), each once, none with i == j."""
    meet = (i != j) & (lo[i] <= hi[j]).all(axis=1) & (lo[j] <= hi[i]).all(axis=1)
    pair = np.sort(np.minimum(i[meet], j[meet]) * k + np.maximum(i[meet], j[meet]))
    if len(pair):
        pair = pair[np.append(True, pair[1:] != pair[:-1])]
    return pair // k, pair % k


def points_in_boxes(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Chunks (p, b) of point indices and box indices such that point p may lie in box b
    (closed). A uniform grid of about one cell per point; each box looks up its rows of cells."""
    if len(points) == 0 or len(lo) == 0:
        return
    origin = np.minimum(points.min(axis=0), lo.min(axis=0))
    extent = float((np.maximum(points.max(axis=0), hi.max(axis=0)) - origin).max())
    if not extent > 0:
        yield np.repeat(np.arange(len(points)), len(lo)), np.tile(np.arange(len(lo)), len(points))
        return
    cells = max(1, int(np.sqrt(len(points))))
    cell = extent / cells
    px, py = _cell_index(points, origin, cell, cells)
    keys = py * _ROW + px
    order = np.argsort(keys)
    keys = keys[order]
    x0, y0 = _cell_index(lo, origin, cell, cells)
    x1, y1 = _cell_index(hi, origin, cell, cells)
    # One query per (box, row of cells it covers): the points of that row between its columns.
    rows = y1 - y0 + 1
    box = np.repeat(np.arange(len(lo)), rows)
    row = np.repeat(y0, rows) + _ramp(rows)
    left = np.searchsorted(keys, row * _ROW + x0[box], "left")
    right = np.searchsorted(keys, row * _ROW + x1[box], "right")
    for queries, found in _matches(left, right):
        yield order[found], box[queries]


def _cell_index(X: np.ndarray, origin: np.ndarray, cell: float, cells: int) -> tuple[np.ndarray, np.ndarray]:
    index = np.clip(np.floor((X - origin) / cell), 0, cells).astype(np.int64)
    return index[:, 0], index[:, 1]


def _box_cells(lo, hi, ids, origin, cell):
    """(keys, ids): each box of ``ids`` once per grid cell that its box meets."""
    x0 = np.floor((lo[ids] - origin) / cell).astype(np.int64)
    x1 = np.floor((hi[ids] - origin) / cell).astype(np.int64)
    spans = x1 - x0 + 1
    counts = spans[:, 0] * spans[:, 1]
    owner = np.repeat(np.arange(len(ids)), counts)
    step = _ramp(counts)
    width = spans[owner, 0]
    cx = x0[owner, 0] + step % width
    cy = x0[owner, 1] + step // width
    return cy * _ROW + cx, ids[owner]


def _matches(left: np.ndarray, right: np.ndarray):
    """Chunks (queries, positions): for each query q, the positions left[q] <= p < right[q]
    (of some sorted array), at most CHUNK pairs a chunk (or one query's, if more)."""
    counts = np.maximum(right - left, 0)
    ends = np.cumsum(counts)
    start = 0
    while start < len(counts):
        base = int(ends[start - 1]) if start else 0
        stop = max(int(np.searchsorted(ends, base + CHUNK, "right")), start + 1)
        c = counts[start:stop]
        queries = start + np.repeat(np.arange(len(c)), c)
        yield queries, left[queries] + _ramp(c)
        start = stop


def _ramp(counts: np.ndarray) -> np.ndarray:
    """0, 1, ..., counts[0]-1, 0, 1, ..., counts[1]-1, ... as one array."""
    total = int(counts.sum())
    return np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(counts) - counts, counts)


def _all_pairs(k: int) -> tuple[np.ndarray, np.ndarray]:
    i, j = np.triu_indices(k, 1)
    return i.astype(np.int64), j.astype(np.int64)
