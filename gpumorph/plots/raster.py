"""Triangles, segments and dots drawn into an RGB image with numpy, in bulk: a million
triangles fill in about a second. A triangle covers the pixels whose centres lie inside it
(either orientation); a triangle too small to cover a pixel centre covers none, so highlights
add a dot at their centroids (:func:`fill_dots`)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Panel", "draw_segments", "fill_dots", "fill_triangles", "triangle_pixel_areas"]

_CHUNK = 1 << 21  # candidate pixels tested at once


@dataclass(frozen=True)
class Panel:
    """A world-to-image map: world (x, y), y up, to pixel (column, row) coordinates, row down:
    column = x0 + (x - cx) * scale, row = y0 - (y - cy) * scale."""

    cx: float
    cy: float
    x0: float
    y0: float
    scale: float

    def to_pixels(self, X) -> np.ndarray:
        X = np.asarray(X, dtype=np.float64)
        return np.stack([self.x0 + (X[..., 0] - self.cx) * self.scale,
                         self.y0 - (X[..., 1] - self.cy) * self.scale], axis=-1)


def triangle_pixel_areas(Xp: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Unsigned areas in square pixels of triangles F of pixel positions Xp."""
    a, b, c = Xp[F[:, 0]], Xp[F[:, 1]], Xp[F[:, 2]]
    return 0.5 * np.abs((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def fill_triangles(image: np.ndarray, Xp: np.ndarray, F: np.ndarray, color) -> None:
    """Set the pixels of ``image`` (H, W, 3) whose centres lie in a triangle of F (vertex
    positions Xp in pixels) to ``color``."""
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    if not len(F):
        return
    height, width = image.shape[:2]
    corners = Xp[F]  # (k, 3, 2)
    lo, hi = corners.min(axis=1), corners.max(axis=1)
    # pixel (i, j) has its centre at (j + 0.5, i + 0.5)
    jlo = np.clip(np.ceil(lo[:, 0] - 0.5), 0, width).astype(np.int64)
    jhi = np.clip(np.floor(hi[:, 0] - 0.5), -1, width - 1).astype(np.int64)
    ilo = np.clip(np.ceil(lo[:, 1] - 0.5), 0, height).astype(np.int64)
    ihi = np.clip(np.floor(hi[:, 1] - 0.5), -1, height - 1).astype(np.int64)
    w, h = np.maximum(jhi - jlo + 1, 0), np.maximum(ihi - ilo + 1, 0)
    counts = w * h
    keep = np.flatnonzero(counts > 0)
    if not len(keep):
        return
    ends = np.cumsum(counts[keep])
    start = 0
    while start < len(keep):
        base = ends[start - 1] if start else 0
        stop = max(int(np.searchsorted(ends, base + _CHUNK, side="right")), start + 1)
        _fill_chunk(image, corners, keep[start:stop], jlo, ilo, w, counts, color)
        start = stop


def _fill_chunk(image, corners, tris, jlo, ilo, w, counts, color) -> None:
    reps = counts[tris]
    which = np.repeat(tris, reps)
    offsets = np.cumsum(reps) - reps
    local = np.arange(int(reps.sum()), dtype=np.int64) - np.repeat(offsets, reps)
    cols = jlo[which] + local % w[which]
    rows = ilo[which] + local // w[which]
    px, py = cols + 0.5, rows + 0.5
    c = corners[which]
    signs = []
    for k in range(3):
        a, b = c[:, k], c[:, (k + 1) % 3]
        signs.append((b[:, 0] - a[:, 0]) * (py - a[:, 1]) - (b[:, 1] - a[:, 1]) * (px - a[:, 0]))
    s0, s1, s2 = signs
    inside = ((s0 >= 0) & (s1 >= 0) & (s2 >= 0)) | ((s0 <= 0) & (s1 <= 0) & (s2 <= 0))
    image[rows[inside], cols[inside]] = color


def fill_dots(image: np.ndarray, points: np.ndarray, color, radius: int = 1) -> None:
    """Squares of side 2 radius + 1 pixels centred on ``points`` (k, 2) in pixels."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if not len(points):
        return
    height, width = image.shape[:2]
    centre = np.floor(points).astype(np.int64)
    dx, dy = np.meshgrid(np.arange(-radius, radius + 1), np.arange(-radius, radius + 1))
    cols = (centre[:, 0, None] + dx.ravel()[None, :]).ravel()
    rows = (centre[:, 1, None] + dy.ravel()[None, :]).ravel()
    inside = (cols >= 0) & (cols < width) & (rows >= 0) & (rows < height)
    image[rows[inside], cols[inside]] = color


def draw_segments(image: np.ndarray, a: np.ndarray, b: np.ndarray, color, limit: int = 4_000_000) -> None:
    """One-pixel lines from points a (k, 2) to b (k, 2), in pixels, sampled about twice a pixel
    (at most ``limit`` samples in all: longer sets are drawn in parts)."""
    a, b = np.asarray(a, dtype=np.float64).reshape(-1, 2), np.asarray(b, dtype=np.float64).reshape(-1, 2)
    if not len(a):
        return
    height, width = image.shape[:2]
    steps = np.ceil(2 * np.abs(b - a).max(axis=1)).astype(np.int64) + 1
    steps = np.minimum(steps, 4 * (width + height))  # a segment far off the image is clipped anyway
    ends = np.cumsum(steps)
    start = 0
    while start < len(a):
        base = ends[start - 1] if start else 0
        stop = max(int(np.searchsorted(ends, base + limit, side="right")), start + 1)
        n = steps[start:stop]
        which = np.repeat(np.arange(start, stop), n)
        offsets = np.cumsum(n) - n
        f = (np.arange(int(n.sum())) - np.repeat(offsets, n)) / np.maximum(np.repeat(n, n) - 1, 1)
        p = a[which] + (b[which] - a[which]) * f[:, None]
        cols, rows = np.floor(p[:, 0]).astype(np.int64), np.floor(p[:, 1]).astype(np.int64)
        inside = (cols >= 0) & (cols < width) & (rows >= 0) & (rows < height)
        image[rows[inside], cols[inside]] = color
        start = stop
