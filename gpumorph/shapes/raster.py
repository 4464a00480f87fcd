"""Outlines from images: the silhouette of a PNG's alpha channel (or of a luminance
threshold), traced by marching squares and simplified.

Inside is alpha >= 1/2 or, with ``threshold`` X (or in an image without alpha, or whose alpha
is 1/2 or more everywhere, X = 1/2),
luminance < X after compositing over white: a dark drawing on a light ground. The largest
4-connected region is the shape; the regions of background it encloses are its holes, except
those smaller than ``MIN_HOLE_FRACTION`` of its area (filled: specks, not holes). Pixel (row r,
column c) covers [c, c+1] x [H-r-1, H-r]: image up is +y.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage

from gpumorph.mesh import MeshError
from gpumorph.pictures import PictureError, read_picture
from gpumorph.shapes import geometry as geo
from gpumorph.shapes.outline import Outline, make_outline

# Enclosed background smaller than this fraction of the shape is filled, not a hole.
MIN_HOLE_FRACTION = 0.002
# Douglas-Peucker tolerance of the traced contour, in pixels.
SIMPLIFY_PIXELS = 0.25

# Corners of a marching-squares cell: bit 8 top-left, 4 top-right, 2 bottom-right, 1 bottom-left.
_CORNERS = {8: (0.0, 0.0), 4: (1.0, 0.0), 2: (1.0, 1.0), 1: (0.0, 1.0)}
# Cell edges: top, right, bottom, left, as (row offset, column offset, horizontal?).
_EDGES = {"T": (0, 0, True), "R": (0, 1, False), "B": (1, 0, True), "L": (0, 0, False)}
_MIDPOINTS = {"T": (0.5, 0.0), "R": (1.0, 0.5), "B": (0.5, 1.0), "L": (0.0, 0.5)}
# Saddles (5, 10) keep the two inside corners apart, as 4-connected labelling does.
_CASES = {1: ["LB"], 2: ["BR"], 3: ["LR"], 4: ["TR"], 5: ["TR", "LB"], 6: ["TB"], 7: ["TL"], 8: ["TL"],
          9: ["TB"], 10: ["TL", "BR"], 11: ["TR"], 12: ["LR"], 13: ["RB"], 14: ["LB"]}  # fmt: skip


def _oriented_cases() -> dict:
    """Each case's segments directed so that the inside lies on their left (x right, y down)."""
    table = {}
    for case, pairs in _CASES.items():
        out = []
        for pair in pairs:
            a, b = np.array(_MIDPOINTS[pair[0]]), np.array(_MIDPOINTS[pair[1]])
            d, m = b - a, (a + b) / 2
            left = [bit for bit, c in _CORNERS.items() if geo.cross(d, np.array(c) - m) > 0]
            right = [bit for bit in _CORNERS if bit not in left]
            # The smaller side is the corner(s) the segment cuts off: all alike.
            side, flip = (left, False) if len(left) <= len(right) else (right, True)
            inside_left = bool(case & side[0]) != flip
            out.append(pair if inside_left else pair[::-1])
        table[case] = out
    return table


_ORIENTED = _oriented_cases()


def read_png(path, *, threshold: float | None = None, data: bytes | None = None) -> Outline:
    """The silhouette outline of the image at ``path`` (see the module docstring), or of the
    file's bytes ``data`` already read (``path`` then only names it)."""
    try:
        image = read_picture(path if data is None else data)
    except PictureError as error:
        raise MeshError(f"{path}: {error}") from None
    except Exception as error:  # Pillow raises many kinds for unreadable images
        raise MeshError(f"{path}: cannot read it as an image ({type(error).__name__}: {error})") from None
    if image is None:
        raise MeshError(f"{path}: cannot read it as an image (not a format Pillow knows)")
    x = _unit(image, path)
    field, level, how = silhouette_field(x, threshold, path)
    return trace_outline(field, level, name=str(path), how=how, colours=x[..., :3] if x.shape[2] >= 3 else x[..., :1])


def _unit(image: np.ndarray, path) -> np.ndarray:
    """The image as (H, W, channels) floats, 1 the full scale of its type."""
    if image.ndim == 2:
        image = image[..., None]
    if image.ndim != 3 or image.shape[2] not in (1, 2, 3, 4):
        raise MeshError(f"{path}: not a grey, grey+alpha, RGB or RGBA image (shape {image.shape})")
    if image.dtype == np.float64:
        return image  # already so (read_png's, passed on to silhouette_field)
    peak = float(np.iinfo(image.dtype).max) if image.dtype.kind in "ui" else 1.0
    return image.astype(np.float64) / peak


def silhouette_field(image: np.ndarray, threshold, path) -> tuple[np.ndarray, float, str]:
    """(value (H, W), level, description): inside where value > level."""
    x = _unit(image, path)
    channels = x.shape[2]
    has_alpha = channels in (2, 4)
    colour = x[..., :-1] if has_alpha else x
    alpha = x[..., -1] if has_alpha else np.ones(x.shape[:2])
    if threshold is None and has_alpha and (alpha < 0.5).any():
        return alpha, 0.5, "alpha >= 0.5"
    if threshold is not None and not 0.0 <= threshold <= 1.0:
        raise MeshError(f"{path}: --threshold must lie in [0, 1], got {threshold}")
    level = 0.5 if threshold is None else float(threshold)
    luminance = colour[..., 0] if colour.shape[2] == 1 else colour[..., :3] @ np.array([0.2126, 0.7152, 0.0722])
    luminance = alpha * luminance + (1.0 - alpha)  # over white
    return -luminance, -level, f"luminance < {level:g}"


def trace_outline(field: np.ndarray, level: float, *, name: str = "image", how: str = "", colours=None) -> Outline:
    """The outline of the largest region where field > level, with its holes; with ``colours``
    (H, W, 3, or 1 for grey) in [0, 1], its ``colour`` is their mean over the region (render
    --fill auto)."""
    inside = field > level
    labels, count = ndimage.label(inside)
    if count == 0:
        raise MeshError(f"{name}: the silhouette is empty (no pixel with {how or 'value above the level'})")
    sizes = np.bincount(labels.ravel())[1:]
    shape = labels == 1 + int(np.argmax(sizes))
    filled = ndimage.binary_fill_holes(shape)
    gaps, n_gaps = ndimage.label(filled & ~shape, structure=np.ones((3, 3)))
    if n_gaps:
        gap_sizes = np.bincount(gaps.ravel())[1:]
        small = np.flatnonzero(gap_sizes < max(4.0, MIN_HOLE_FRACTION * shape.sum())) + 1
        shape |= np.isin(gaps, small)
    low = level - 1.0
    # Outside the shape, only values above the level (other regions) change: the rim keeps its
    # anti-aliased values, which place the contour between pixels.
    value = np.where(shape, np.maximum(field, level + 1e-6), np.where(field > level, low, field))
    value = np.pad(value, 1, constant_values=low)
    loops = marching_squares(value, level)
    height = field.shape[0]
    rings = []
    for ring in loops:
        xy = np.stack([ring[:, 1] - 0.5, height - ring[:, 0] + 0.5], axis=1)  # padding offset 1
        xy = simplify_ring(xy, SIMPLIFY_PIXELS)
        if len(xy) >= 3:
            rings.append(xy)
    if not rings:
        raise MeshError(f"{name}: the silhouette is too small to trace")
    areas = np.array([abs(geo.ring_area(r)) for r in rings])
    k = int(np.argmax(areas))
    holes = [r for j, r in enumerate(rings) if j != k]
    outline = make_outline(rings[k], holes, name=name, kind="png")
    # the other regions (those in its holes too), less those that filled specks joined to it,
    # and less specks themselves: regions under MIN_HOLE_FRACTION of the shape, as for holes
    other = np.bincount(labels[(labels > 0) & ~shape], minlength=count + 1)
    outline.left_out = int(np.sum(other >= max(4.0, MIN_HOLE_FRACTION * shape.sum())))
    if colours is not None:
        mean = np.clip(colours[shape].mean(axis=0), 0.0, 1.0)
        outline.colour = tuple(float(c) for c in np.resize(mean, 3))
    return outline


def marching_squares(value: np.ndarray, level: float) -> list[np.ndarray]:
    """Closed contours of value (H, W) at ``level`` as (k, 2) arrays of (row, column)
    positions; the border must be below the level. Each edge crossing is one point."""
    H, W = value.shape
    inside = value > level
    case = (8 * inside[:-1, :-1] + 4 * inside[:-1, 1:] + 2 * inside[1:, 1:] + inside[1:, :-1]).astype(np.int64)
    starts, ends = [], []
    for c, pairs in _ORIENTED.items():
        rows, cols = np.nonzero(case == c)
        for pair in pairs:
            starts.append(_edge_id(rows, cols, pair[0], W))
            ends.append(_edge_id(rows, cols, pair[1], W))
    if not starts:
        return []
    start, end = np.concatenate(starts), np.concatenate(ends)
    ids, compact = np.unique(np.concatenate([start, end]), return_inverse=True)
    nxt = np.full(len(ids), -1, dtype=np.int64)
    nxt[compact[: len(start)]] = compact[len(start) :]
    points = _edge_points(ids, value, level, W)
    seen = np.zeros(len(ids), dtype=bool)
    loops = []
    for first in range(len(ids)):
        if seen[first] or nxt[first] < 0:
            continue
        chain, k = [], first
        while not seen[k]:
            seen[k] = True
            chain.append(k)
            k = nxt[k]
        loops.append(points[chain])
    return loops


def _edge_id(rows, cols, edge: str, W: int) -> np.ndarray:
    dr, dc, horizontal = _EDGES[edge]
    return 2 * ((rows + dr) * W + cols + dc) + (0 if horizontal else 1)


def _edge_points(ids: np.ndarray, value: np.ndarray, level: float, W: int) -> np.ndarray:
    node, vertical = ids // 2, ids % 2 == 1
    r, c = node // W, node % W
    r2, c2 = r + vertical, c + ~vertical
    a, b = value[r, c], value[r2, c2]
    t = np.clip((level - a) / (b - a), 0.0, 1.0)
    return np.stack([r + t * vertical, c + t * ~vertical], axis=1).astype(np.float64)


def simplify_ring(X: np.ndarray, tolerance: float) -> np.ndarray:
    """Douglas-Peucker on a closed ring: the points farther than ``tolerance`` from the chord
    of their run, recursively; the ring is cut at its two mutually farthest points first."""
    n = len(X)
    if n <= 4:
        return X
    a = 0
    b = int(np.argmax(((X - X[a]) ** 2).sum(axis=1)))
    keep = np.zeros(n, dtype=bool)
    keep[[a, b]] = True
    stack = [(a, b), (b, n)]
    ring = np.concatenate([X, X[:1]])
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        p, q = ring[i], ring[j]
        d = q - p
        seg = ring[i + 1 : j]
        length = float(np.hypot(*d))
        if length == 0:
            dist = np.hypot(*(seg - p).T)
        else:
            dist = np.abs(geo.cross(d, seg - p)) / length
        k = int(np.argmax(dist))
        if dist[k] > tolerance:
            m = i + 1 + k
            keep[m % n] = True
            stack.extend([(i, m), (m, j)])
    return X[keep]
