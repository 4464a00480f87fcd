"""An outline: one closed outer ring, counter-clockwise, with its holes, clockwise.

Every reader returns an :class:`Outline`; :func:`make_outline` is the one place where a ring
is checked (enough distinct points, an area, no self-crossing, holes inside and apart) and
oriented. Problems are a :class:`~gpumorph.mesh.MeshError` whose message starts with the
input's name.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gpumorph.mesh import MeshError
from gpumorph.mesh.arrays import SCALE_RULE, scale_problem
from gpumorph.shapes import geometry as geo


@dataclass
class Outline:
    """A polygon with holes, as read.

    Attributes:
        outer: (n, 2) float64, the outer ring, counter-clockwise, not closed (the last point is
            not the first repeated).
        holes: list of (k, 2) float64 rings, clockwise.
        nodes: (p,) int64, for each point of the input's own listing (a CSV row, an SVG path's
            segment end point, a traced contour vertex), its index in ``outer``: what landmark
            indices refer to.
        name: the file (or "source"/"target" for arrays), for messages and provenance.
        kind: how it was read ("points", "json", "svg", "png", "array").
        colour: (r, g, b) sRGB in [0, 1] of the drawing, where the file says (an SVG shape's
            fill, or its stroke where it has none; a picture's mean colour inside its
            silhouette), else None.
        left_out: how many other parts of the drawing the outline leaves out: an SVG shape's
            other subpaths that begin a filled area outside its outline or in its holes (each
            judged by its first point), a picture's other regions (specks under
            raster.MIN_HOLE_FRACTION of its area not counted). A pair morphs one connected
            shape.
        passed_over: how many other shapes of an SVG drawing paint something, besides the one
            read (a background rect not counted; 0 where an id chose the shape).
    """

    outer: np.ndarray
    holes: list = field(default_factory=list)
    nodes: np.ndarray | None = None
    name: str = "outline"
    kind: str = "array"
    colour: tuple | None = None
    left_out: int = 0
    passed_over: int = 0

    @property
    def perimeter(self) -> float:
        return float(geo.ring_lengths(self.outer).sum())

    @property
    def area(self) -> float:
        """The area inside the outer ring minus the holes."""
        return geo.ring_area(self.outer) + sum(geo.ring_area(h) for h in self.holes)


def _clean_ring(X, name: str, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Drop a closing repeat and consecutive duplicates; returns (ring, index of each input
    point in the ring)."""
    try:
        X = np.asarray(X, dtype=np.float64)
    except (TypeError, ValueError):
        raise MeshError(f"{name}: the {what} is not a list of (x, y) numbers") from None
    if X.ndim != 2 or X.shape[1] != 2:
        raise MeshError(f"{name}: the {what} must be (x, y) points, got an array of shape {X.shape}")
    if not np.isfinite(X).all():
        k = int(np.argmax(~np.isfinite(X).all(axis=1)))
        raise MeshError(f"{name}: point {k} of the {what} is not finite: {X[k].tolist()}")
    n = len(X)
    if n == 0:
        raise MeshError(f"{name}: the {what} has no points")
    problem = scale_problem(X, f"the {what}", "point")
    if problem:
        raise MeshError(f"{name}: {problem}; {SCALE_RULE}: rescale the outline")
    tol = geo.EPS * geo.scale_of(X)
    # A point equal to the one before it (or the last equal to the first) is the same node.
    same = np.zeros(n, dtype=bool)
    same[1:] = (np.abs(X[1:] - X[:-1]) <= tol).all(axis=1)
    keep = ~same
    index = np.cumsum(keep) - 1
    ring = X[keep]
    if len(ring) > 1 and (np.abs(ring[-1] - ring[0]) <= tol).all():
        ring = ring[:-1]
        index[index == len(ring)] = 0
    return ring, index.astype(np.int64)


def _check_ring(X: np.ndarray, name: str, what: str) -> None:
    if len(X) < 3:
        raise MeshError(f"{name}: the {what} has {len(X)} distinct point(s); a closed outline needs at least 3")
    crossings = geo.ring_self_crossings(X)
    if len(crossings):
        i, j = (int(v) for v in crossings[0])
        raise MeshError(
            f"{name}: the {what} crosses itself: its edges {i} ({_fmt(X[i])}-{_fmt(X[(i + 1) % len(X)])}) and "
            f"{j} ({_fmt(X[j])}-{_fmt(X[(j + 1) % len(X)])}) meet ({len(crossings)} such pairs)"
        )
    scale = geo.scale_of(X)
    if abs(geo.ring_area(X)) <= 1e-9 * scale * scale:
        raise MeshError(f"{name}: the {what} encloses no area (its points are collinear)")


def _fmt(p) -> str:
    return f"({p[0]:.6g}, {p[1]:.6g})"


def make_outline(outer, holes=(), *, name: str = "outline", kind: str = "array", nodes=None) -> Outline:
    """Check and orient a polygon with holes.

    outer: (n, 2) points of the outer ring in either orientation; a repeated closing point and
    consecutive duplicates are dropped. holes: rings inside it. nodes: for each point of the
    input's own listing, its index in ``outer`` as given (default: each point of ``outer``).
    Raises MeshError (naming ``name``) for fewer than 3 distinct points, no area, a ring that
    crosses itself, a hole outside the outer ring or crossing another ring, coordinates beyond
    gpumorph.mesh.MAX_COORDINATE or a ring less than MIN_EXTENT across.
    """
    ring, index = _clean_ring(outer, name, "outline")
    _check_ring(ring, name, "outline")
    raw_nodes = np.arange(len(index)) if nodes is None else np.asarray(nodes, dtype=np.int64)
    node_index = index[raw_nodes]
    if geo.ring_area(ring) < 0:
        ring = ring[::-1].copy()
        node_index = (len(ring) - 1 - node_index) % len(ring)
    oriented_holes = []
    for k, hole in enumerate(holes):
        h, _ = _clean_ring(hole, name, f"hole {k}")
        _check_ring(h, name, f"hole {k}")
        if geo.ring_area(h) > 0:
            h = h[::-1].copy()
        if len(geo.rings_cross(ring, h)):
            raise MeshError(f"{name}: hole {k} crosses or touches the outline")
        if not geo.points_in_ring(h[:1], ring)[0]:
            raise MeshError(f"{name}: hole {k} lies outside the outline")
        for j, other in enumerate(oriented_holes):
            if len(geo.rings_cross(other, h)) or geo.points_in_ring(h[:1], other)[0] or geo.points_in_ring(
                other[:1], h
            )[0]:
                raise MeshError(f"{name}: holes {j} and {k} overlap or touch")
        oriented_holes.append(np.ascontiguousarray(h))
    return Outline(np.ascontiguousarray(ring), oriented_holes, node_index, name, kind)


def as_outline(value, name: str) -> Outline:
    """An Outline from an Outline, an (n, 2) array of the outer ring, or a dict with "outer"
    and optional "holes"."""
    if isinstance(value, Outline):
        return value
    if isinstance(value, dict):
        if "outer" not in value:
            raise MeshError(f"{name}: a dict outline needs an 'outer' ring (and optional 'holes')")
        unknown = sorted(map(str, set(value) - {"outer", "holes"}))
        if unknown:  # a misspelt "holes" would drop every hole without a word
            raise MeshError(f"{name}: a dict outline has the keys 'outer' and 'holes' only, got {', '.join(unknown)}")
        return make_outline(value["outer"], value.get("holes", ()), name=name, kind="array")
    return make_outline(value, name=name, kind="array")
