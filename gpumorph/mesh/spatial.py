"""Candidate pairs for geometric tests without testing all pairs: segments that may meet, and
points that may lie in boxes. The caller tests each candidate exactly.

Segments: a grid (vectorised numpy) finds every pair whose boxes meet; where boxes crowd (long
segments converging, as in a star of thin spikes, give a number of pairs quadratic in their
count) a sweep line (Shamos & Hoey 1976) takes over, whose candidates are the segments that
become neighbours along the sweep: O(k log k) comparisons, in Python. Results come in chunks,
so that crowded input costs time, never a huge allocation.
"""
from __future__ import annotations

import bisect
from collections.abc import Iterator

import numpy as np

from gpumorph.mesh.arrays import column_bounds

# Candidate pairs per chunk: bounded memory (a few arrays of this many int64).
CHUNK = 1 << 21

GRID_BUDGET = 64
"""Grid candidates allowed per segment before the sweep takes over: about where the sweep's
per-segment cost in Python equals the grid's per-candidate cost (a boundary curve gives a
few). 0 makes every search a sweep (the tests run both)."""

# Grid levels span at most this factor between the finest cell and the whole extent: boxes
# smaller than the finest cell share it (more candidates, never missed pairs).
_FINEST = 2.0**-24

# Cell coordinates are below 2**26 (extent / finest cell, plus a margin): one int64 key each.
_ROW = np.int64(1 << 31)

# The sweep runs along a direction turned by this angle (radians) from x, so that the
# vertical segments of grid-like meshes are not vertical to it.
_SWEEP_TURN = 0.3217505543966422  # atan(1/3)


def segment_pairs(a: np.ndarray, b: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Chunks (i, j), i < j, of candidate pairs among the segments a[i] -> b[i] (k, 2).

    Every pair of segments that meet (cross, touch, overlap) is among them, or, where the grid
    is crowded, every pair that meets first at some point of the sweep.
    """
    k = len(a)
    if k < 2:
        return
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    plan = _grid_plan(lo, hi)
    if sum(int(np.maximum(right - left, 0).sum()) for _, _, _, left, right in plan) > GRID_BUDGET * (k + 64):
        yield _sweep_pairs(a, b)
        return
    for rows_ids, found_ids, _, left, right in plan:
        for rows, found in _matches(left, right):
            yield _meeting(lo, hi, rows_ids[rows], found_ids[found], k)


def _grid_plan(lo: np.ndarray, hi: np.ndarray) -> list:
    """The grid's lookups before any pair is made: [(query ids, table ids, level, left, right)],
    table positions left..right of each query, so that their number is known first.

    Each box goes to the grid level whose cells are at least its size, so it meets at most
    2 x 2 cells there (3 x 3 with rounding); each box is looked up at its own and every coarser
    level, so a pair of boxes is found at the level of the larger.
    """
    size = (hi - lo).max(axis=1)
    origin, top = column_bounds(lo)[0], column_bounds(hi)[1]
    extent = float((top - origin).max())
    if not extent > 0:  # every box one point: all pairs
        ids = np.arange(len(lo))
        return [(ids, ids, 0, ids + 1, np.full(len(lo), len(lo)))]
    positive = size[size > 0]
    base = max(float(positive.min()) if len(positive) else extent, extent * _FINEST)
    level = np.ceil(np.log2(np.maximum(size, base) / base)).astype(np.int64)
    level += base * np.exp2(level) < size  # rounding in log2
    plan = []
    for L in np.unique(level):
        cell = base * 2.0 ** int(L)
        keys, ids = _box_cells(lo, hi, np.flatnonzero(level == L), origin, cell)
        order = np.argsort(keys)
        keys, ids = keys[order], ids[order]
        # Boxes of this level sharing a cell: each with those after it in the cell's run.
        plan.append((ids, ids, L, np.arange(1, len(keys) + 1), np.searchsorted(keys, keys, "right")))
        finer = np.flatnonzero(level < L)
        if len(finer):
            q_keys, q_ids = _box_cells(lo, hi, finer, origin, cell)
            plan.append((q_ids, ids, L, np.searchsorted(keys, q_keys, "left"), np.searchsorted(keys, q_keys, "right")))
    return plan


def _meeting(lo, hi, i, j, k):
    """The pairs (i, j) whose boxes meet (closed), as (min, max), each once, none with i == j."""
    meet = (i != j) & (lo[i] <= hi[j]).all(axis=1) & (lo[j] <= hi[i]).all(axis=1)
    pair = np.sort(np.minimum(i[meet], j[meet]) * k + np.maximum(i[meet], j[meet]))
    if len(pair):
        pair = pair[np.append(True, pair[1:] != pair[:-1])]
    return pair // k, pair % k


def _sweep_pairs(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of segments that are neighbours, ordered by height, at some event of a sweep.

    Segments enter at their left end and leave at their right end (entries first where both
    fall at one point); each entry is compared with its two neighbours, each exit joins its
    two. Until two segments cross, the order by height holds, and the first crossing or
    contact is between segments that were neighbours just before it.
    """
    turn = np.array([[np.cos(_SWEEP_TURN), np.sin(_SWEEP_TURN)], [-np.sin(_SWEEP_TURN), np.cos(_SWEEP_TURN)]])
    p, q = a @ turn.T, b @ turn.T
    swap = (q[:, 0] < p[:, 0]) | ((q[:, 0] == p[:, 0]) & (q[:, 1] < p[:, 1]))
    left, right = np.where(swap[:, None], q, p), np.where(swap[:, None], p, q)
    run = right[:, 0] - left[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(run > 0, (right[:, 1] - left[:, 1]) / np.where(run > 0, run, 1.0), np.inf)
    k = len(a)
    x = np.concatenate([left[:, 0], right[:, 0]])
    y = np.concatenate([left[:, 1], right[:, 1]])
    leaving = np.repeat([0, 1], k)
    events = np.lexsort((y, leaving, x))
    x0, y0, x1, slopes = left[:, 0].tolist(), left[:, 1].tolist(), right[:, 0].tolist(), slope.tolist()
    status: list[int] = []
    found: list[tuple[int, int]] = []
    here = 0.0

    def height(j):
        return (y0[j] if slopes[j] == np.inf else y0[j] + (here - x0[j]) * slopes[j], slopes[j])

    for e in events.tolist():
        s = e % k
        if e >= k:  # s leaves: its neighbours meet
            here = x1[s]
            at = _find(status, s, bisect.bisect_left(status, height(s), key=height))
            del status[at]
            if 0 < at < len(status):
                found.append((status[at - 1], status[at]))
            continue
        here = x0[s]
        at = bisect.bisect_left(status, (y0[s], slopes[s]), key=height)
        status.insert(at, s)
        if at > 0:
            found.append((status[at - 1], s))
        if at + 1 < len(status):
            found.append((s, status[at + 1]))
    if not found:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    pairs = np.array(found, dtype=np.int64)
    return np.minimum(pairs[:, 0], pairs[:, 1]), np.maximum(pairs[:, 0], pairs[:, 1])


def _find(status: list, s: int, near: int) -> int:
    """The position of s in the status, looked for at ``near`` first (rounding may put ties a
    few places off), then everywhere."""
    for at in range(max(near - 4, 0), min(near + 5, len(status))):
        if status[at] == s:
            return at
    return status.index(s)


def points_in_boxes(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Chunks (p, b) of point indices and box indices such that point p may lie in box b
    (closed). A uniform grid of about one cell per point; each box looks up its rows of cells."""
    if len(points) == 0 or len(lo) == 0:
        return
    origin, top = column_bounds(points, lo)[0], column_bounds(points, hi)[1]
    extent = float((top - origin).max())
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
