"""Outlines from SVG: a <path> (commands M L H V C S Q T A Z, absolute and relative), a
<polygon>, or a <rect> (rounded corners too), <circle> or <ellipse> (as the path SVG defines
each to be), with the transforms of the element and its ancestors, sampled into a polyline.

Straight segments keep exactly their end points; curves are sampled finely (at least every
1/1000 of the drawing's size), and :mod:`~gpumorph.shapes.correspond` resamples the result by
arc length. SVG's y axis points down: y is negated, so the outline is upright in the mesh.
The outline's nodes (what landmark indices count) are the segments' end points, in order.
The path data itself is read and sampled in :mod:`gpumorph.shapes.svg_path`, styles
(display, visibility, fill, fill-rule, stroke, transform) come from
:mod:`gpumorph.shapes.svg_style`, and transforms and nested viewports are worked out in
:mod:`gpumorph.shapes.svg_transform`.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import NamedTuple

import numpy as np

from gpumorph.mesh import MeshError
from gpumorph.shapes import geometry as geo
from gpumorph.shapes.outline import Outline, make_outline
from gpumorph.shapes.svg_path import NUMBER, extent, parse_path, sample_segment
from gpumorph.shapes.svg_shapes import basic_shape, polygon_subpaths, shape_length
from gpumorph.shapes.svg_style import Styles, parse_colour
from gpumorph.shapes.svg_transform import (MAX_CLONES, MAX_USE_DEPTH, cyclic_uses, element_ids, parse_css_transform,
                                           parse_transform, symbol_viewport, use_offset, use_target, viewport_drawn,
                                           viewport_size, viewport_transform)

# Curves are sampled at least this finely, relative to the drawing's bounding box.
_SAMPLES_PER_SIZE = 1000
SHAPES = ("path", "polygon", "polyline", "rect", "circle", "ellipse")
_SHAPE_NAMES = "<path>, <polygon>, <polyline>, <rect>, <circle> or <ellipse>"


def read_svg(path, text: str, *, path_id: str | None = None) -> Outline:
    """The element with id ``path_id``, or else the first drawn shape in this order: a filled
    <path> or <polygon> with a closed subpath of some area; a filled <rect>, <circle> or
    <ellipse> of some area; the same with fill="none" (a frame or a guide drawn as a line); last
    a rect that covers the whole canvas (a background). Its largest closed subpath is the
    outline, the closed subpaths inside it that its fill-rule leaves unfilled its holes
    (_outline)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as error:
        raise MeshError(f"{path}: not a readable SVG file ({error})") from None
    ids, basic, passed, drawn = [], None, None, {}
    unfilled = {"path": None, "basic": None}  # the first of each kind with fill="none"
    background, canvas = None, _canvas(root)  # a rect that covers the whole canvas
    skipped = []  # <use> clones past the limits
    for index, (element, matrix, paint) in enumerate(_walk(root, np.eye(3), skipped)):
        tag = element.tag.rsplit("}", 1)[-1]
        no_fill, evenodd = paint.no_fill, paint.evenodd
        if paint.invisible and tag in SHAPES:  # visibility: hidden
            continue
        if element.get("id") is not None:
            drawn.setdefault(element.get("id"), tag)
        if tag not in SHAPES:
            continue
        ident = element.get("id")
        if ident:
            ids.append(ident)
        if path_id is not None and ident != path_id:
            continue
        where = f"{path}: {tag}" + (f" id={ident!r}" if ident else "")
        if tag in ("path", "polygon", "polyline"):
            subpaths = (parse_path(element.get("d", ""), where) if tag == "path"
                        else polygon_subpaths(element, where, tag))
        elif path_id is None and (basic is not None or no_fill and unfilled["basic"] is not None):
            continue
        else:
            try:
                subpaths = parse_path(basic_shape(element, tag, where), where)
            except MeshError as error:  # e.g. a background rect of width="100%"
                if path_id is not None:
                    raise
                passed = passed or str(error)
                continue
        closed = [s for s in subpaths if s[2]]
        if not closed:
            if path_id is not None:
                raise MeshError(f"{where} has no closed subpath (end it with Z)" if tag == "path" else
                                f"{where} is open: its last point is not its first (close it, or make it a "
                                f"<polygon>)" if tag == "polyline" else
                                f"{where} has no area (a width, height or radius of 0)")
            continue
        if tag in ("path", "polygon", "polyline") or path_id is not None:
            rings = _rings(closed, matrix)
            if path_id is None and _no_area(rings):  # e.g. a stroked line "M0 0 L10 0 Z" before the shape
                passed = passed or f"{where}, which encloses no area"
                continue
            if path_id is None and no_fill:
                unfilled["path"] = unfilled["path"] or (index, (closed, matrix, where, rings, evenodd, paint.colour))
                continue
            return _chosen(root, index, _outline(closed, matrix, where, rings, evenodd, paint.colour), path_id)
        found = (index, (closed, matrix, where, None, evenodd, paint.colour))
        if tag == "rect" and _covers(_rings(closed, matrix), canvas):
            background = background or found
        elif no_fill:
            unfilled["basic"] = unfilled["basic"] or found
        else:
            basic = basic or found
    # filled before unfilled (a frame or a guide drawn as a line), paths before basic shapes, a
    # background rectangle last
    for found in (basic, unfilled["path"], unfilled["basic"], background):
        if found is not None:
            return _chosen(root, found[0], _outline(*found[1]), path_id)
    if path_id is not None:
        if path_id in drawn:
            found = f" (ids found: {', '.join(ids[:10])})" if ids else ""
            raise MeshError(f"{path}: the element with id {path_id!r} is a <{drawn[path_id]}>, not a "
                            f"{_SHAPE_NAMES}{found}")
        if any(element.get("id") == path_id for element in root.iter()):
            raise MeshError(f"{path}: the element with id {path_id!r} is not drawn (it is inside <defs>, a "
                            f"<clipPath>, <mask>, <symbol> or the like, or hidden by display: none or "
                            f"visibility: hidden)")
        listed = ", ".join(ids[:10]) if ids else "none"
        raise MeshError(f"{path}: no {_SHAPE_NAMES} with id {path_id!r} "
                        f"(ids found: {listed})")
    raise MeshError(f"{path}: no closed {_SHAPE_NAMES} found"
                    + (f"; passed over {passed.removeprefix(f'{path}: ')}" if passed else "")
                    + (f"; passed over {len(skipped)} <use> clone(s) nested over {MAX_USE_DEPTH} deep or past "
                       f"the first {MAX_CLONES:,}" if skipped else "") + _hint(root))


def _chosen(root, chosen: int, outline: Outline, path_id) -> Outline:
    """The outline read from the walk's element number ``chosen`` (a <use> draws one element
    in several places), with ``passed_over``: how many other shapes the drawing paints (none
    counted where an id chose)."""
    if path_id is None:
        canvas = _canvas(root)
        outline.passed_over = sum(1 for k, (element, matrix, paint) in enumerate(_walk(root, np.eye(3)))
                                  if k != chosen and _painted_shape(element, matrix, paint, canvas))
    return outline


def _transform(element, styles) -> np.ndarray:
    """The element's transform: CSS's property where a style or a sheet sets one that CSS
    reads, in place of the attribute (as browsers do, a value it cannot read is dropped)."""
    attribute = element.get("transform")
    value = styles.value(element, "transform")
    if value is not None and value != attribute:
        css = parse_css_transform(value)
        if css is not None:
            return css
    return parse_transform(attribute or "")


def _painted_shape(element, matrix, paint, canvas) -> bool:
    """Whether ``element`` is a shape that paints something, filled or stroked, other than a
    background: a visible path, polygon or polyline, or a rect, circle or ellipse of lengths
    read_svg reads that is not a rect covering the whole canvas (a shape a <use> clones comes
    from the walk as itself)."""
    tag = element.tag.rsplit("}", 1)[-1]
    stroked = paint.stroke is not None and paint.stroke.strip().lower() != "none"
    if tag not in SHAPES or paint.invisible or (paint.no_fill and not stroked):
        return False
    if tag in ("path", "polygon", "polyline"):
        return True
    try:
        closed = [s for s in parse_path(basic_shape(element, tag, tag), tag) if s[2]]
    except MeshError:  # e.g. width="100%": a background, or nothing read_svg could read
        return False
    return bool(closed) and not (tag == "rect" and _covers(_rings(closed, matrix), canvas))


def _hint(root) -> str:
    """What to do with a drawing whose shapes are text, references or embedded pictures."""
    tags = {element.tag.rsplit("}", 1)[-1] for element in root.iter() if isinstance(element.tag, str)}
    if "text" in tags:
        return "; its <text> is not an outline: convert it to paths (Inkscape: Path > Object to Path)"
    if any(tag.rsplit("}", 1)[-1] == "use" and not use_target(element)
           for element in root.iter() if isinstance(tag := element.tag, str)):
        return ("; its shapes are <use> references to another file: unlink the clones (Inkscape: Edit > Clone > "
                "Unlink Clone)")
    if "image" in tags:
        return "; it holds an embedded picture: give the picture itself (a PNG silhouette) instead"
    return ""


# Containers whose contents are not drawn where they stand (a clip path's rectangle, a symbol,
# a gradient): an outline is never taken from inside them.
_NOT_DRAWN = ("defs", "clipPath", "mask", "marker", "pattern", "symbol", "metadata", "title", "desc", "style",
              "linearGradient", "radialGradient", "filter")


class Paint(NamedTuple):
    """How an element is painted, as far as choosing an outline needs it (inherited, as SVG's
    fill, fill-rule and visibility are)."""

    fill: str | None = None  # the fill as written (None: not given anywhere, SVG's black)
    evenodd: bool = False  # fill-rule: evenodd
    invisible: bool = False  # visibility: hidden or collapse (a child may be visible again)
    stroke: str | None = None  # the stroke as written (the colour of line art)

    @property
    def no_fill(self) -> bool:
        return self.fill is not None and self.fill.strip().lower() == "none"

    @property
    def colour(self) -> tuple | None:
        """The fill as (r, g, b) in [0, 1] (for fill: none, the stroke's: line art), or None
        where it says no colour (a gradient, no stroke)."""
        if self.no_fill:
            return parse_colour(self.stroke)
        return (0.0, 0.0, 0.0) if self.fill is None else parse_colour(self.fill)


def _walk(element, matrix, skipped=None):
    """(element, its full transform, its Paint) for the element and its descendants that are
    drawn, in document order (not inside _NOT_DRAWN containers, not hidden by display: none;
    styles as svg_style reads them; a nested <svg>'s viewport placed as SVG places it; what a
    <use> clones, after it, where it stands: translated by its x and y, a <symbol> fitted into
    its width and height, inheriting the <use>'s paint; not a use whose clone would hold itself,
    nor clones past MAX_USE_DEPTH deep or MAX_CLONES in all: ``skipped``, a list, gets those)."""
    styles = Styles(element)
    root, canvas = element, _canvas(element)
    ids = element_ids(root)
    cyclic, clones = cyclic_uses(root, ids), 0
    # a stack, not recursion: groups nested thousands deep are still read. Each entry: the
    # element, the transform and paint it inherits, the viewport's size, and the <use>
    # elements cloning it (innermost last)
    size = None if canvas is None else (canvas[1] - canvas[0], canvas[3] - canvas[2])
    stack = [(element, matrix, Paint(), size, ())]
    while stack:
        element, matrix, paint, viewport, uses = stack.pop()
        tag = element.tag.rsplit("}", 1)[-1] if isinstance(element.tag, str) else None
        cloned = bool(uses) and ids.get(use_target(uses[-1])) is element  # what a <use> points at
        if tag is None or (tag in _NOT_DRAWN and not (cloned and tag == "symbol")):
            continue
        if styles.hidden(element) and not (cloned and tag == "symbol"):  # a symbol's display: none is moot
            continue
        matrix = matrix @ _transform(element, styles)
        if (tag == "svg" and element is not root) or (cloned and tag == "symbol"):
            frame = symbol_viewport(element, uses[-1]) if cloned else element
            if not viewport_drawn(frame, viewport):
                continue
            matrix = matrix @ viewport_transform(frame, viewport)
            viewport = viewport_size(frame, viewport)
        fill, rule, visibility, stroke = (styles.value(element, name)
                                          for name in ("fill", "fill-rule", "visibility", "stroke"))
        paint = Paint(paint.fill if fill is None else fill,
                      paint.evenodd if rule is None else rule.strip().lower() == "evenodd",
                      paint.invisible if visibility is None else visibility.strip().lower() in ("hidden", "collapse"),
                      paint.stroke if stroke is None else stroke)
        yield element, matrix, paint
        if tag == "use":
            target = ids.get(use_target(element))
            if target is not None and id(element) not in cyclic:
                if len(uses) < MAX_USE_DEPTH and clones < MAX_CLONES:
                    clones += 1
                    stack.append((target, matrix @ use_offset(element, viewport), paint, viewport, (*uses, element)))
                elif skipped is not None:
                    skipped.append(element)
            continue
        stack.extend((child, matrix, paint, viewport, uses) for child in reversed(element))


def _canvas(root) -> tuple[float, float, float, float] | None:
    """(x0, x1, y0, y1) of the drawing's canvas, upright (y negated), from the root's viewBox,
    else its width and height; None where neither says."""
    box = [float(v) for v in NUMBER.findall(root.get("viewBox", ""))]
    if len(box) == 4 and box[2] > 0 and box[3] > 0:
        return box[0], box[0] + box[2], -(box[1] + box[3]), -box[1]
    try:
        width, height = shape_length(root, "width", "svg"), shape_length(root, "height", "svg")
    except MeshError:  # width="100%": no size of its own
        return None
    return (0.0, width, -height, 0.0) if width and height else None


def _covers(rings, canvas) -> bool:
    """Whether the ring covers the whole canvas (to a millionth of its size): a background.
    False where the drawing gives no canvas."""
    if canvas is None:
        return False
    X = rings[0][0]
    (x0, y0), (x1, y1) = X.min(axis=0), X.max(axis=0)
    slack = 1e-6 * max(canvas[1] - canvas[0], canvas[3] - canvas[2])
    return x0 <= canvas[0] + slack and x1 >= canvas[1] - slack and y0 <= canvas[2] + slack and y1 >= canvas[3] - slack


def _no_area(rings) -> bool:
    """Whether every ring is flat (collinear points), by make_outline's own measure."""
    scale = geo.scale_of(*[X for X, _ in rings])
    return max(abs(geo.ring_area(X)) for X, _ in rings) <= 1e-9 * scale * scale


def _rings(closed, matrix: np.ndarray):
    """Each closed subpath sampled, transformed and upright: (points, nodes)."""
    spacing = geo.scale_of(extent(closed)) / _SAMPLES_PER_SIZE
    rings = []
    for segments, start, _ in closed:
        pieces, nodes = [start[None, :]], [0]
        count = 1
        for segment in segments:
            points = sample_segment(segment, spacing)
            pieces.append(points)
            count += len(points)
            nodes.append(count - 1)
        X = np.concatenate(pieces)
        X = X @ matrix[:2, :2].T + matrix[:2, 2]
        X[:, 1] = -X[:, 1]
        nodes = np.array(nodes[:-1] if len(nodes) > 1 else nodes)  # the last end is the start again
        rings.append((X, nodes))
    return rings


def _outline(closed, matrix: np.ndarray, where: str, rings=None, evenodd: bool = False, colour=None) -> Outline:
    """The outline of an element's closed subpaths: the largest, and as holes the subpaths
    inside it that its fill-rule leaves unfilled: under evenodd every one, under nonzero (SVG's
    default) those whose inside has winding number 0 (one that winds the same way as the
    rings around it is filled)."""
    rings = _rings(closed, matrix) if rings is None else rings
    areas = np.array([geo.ring_area(X) for X, _ in rings])
    signs = np.sign(areas)
    k = int(np.argmax(np.abs(areas)))
    outer, nodes = rings[k]
    # contains[i, j]: ring j's first point lies inside ring i (i != j); each ring tested once
    firsts = np.array([X[0] for X, _ in rings])
    contains = np.array([geo.points_in_ring(firsts, X) for X, _ in rings])
    np.fill_diagonal(contains, False)
    around = signs @ contains  # the winding number just outside each ring
    depth = contains.sum(axis=0)  # how many rings contain it
    holes = [j for j in range(len(rings)) if j != k and contains[k, j]
             and (evenodd or (around[j] != 0 and around[j] + signs[j] == 0))]
    # Nested deeper than a hole (an island in a hole) is not part of this outline.
    holes = [j for j in holes if not any(contains[i, j] for i in holes)]
    # other rings filled just inside and not just outside: the rims of pieces the outline leaves
    # out (apart from it, or islands in its holes)
    rims = (depth % 2 == 0 if evenodd else around == 0) & (signs != 0)
    rims[k] = False
    outline = make_outline(outer, [rings[j][0] for j in holes], name=where, kind="svg", nodes=nodes)
    outline.colour = colour  # the fill's, where it is a colour (render --fill auto)
    outline.left_out = int(rims.sum())
    return outline
