"""SVG's basic shapes as the path data SVG defines them to be: <rect> (rounded corners too),
<circle>, <ellipse>, and the points of a <polygon> or <polyline>, with their lengths in user
units."""
from __future__ import annotations

import math

import numpy as np

from gpumorph.mesh import MeshError
from gpumorph.shapes.svg_path import NUMBER
from gpumorph.shapes.svg_transform import LENGTH, LENGTH_UNITS

__all__ = ["basic_shape", "polygon_subpaths", "shape_length"]

def shape_length(element, name: str, where: str) -> float | None:
    """The attribute ``name`` as a length in user units (a number, or px, in, cm, mm, pt, pc);
    None where it is absent or "auto"."""
    text = element.get(name)
    if text is None or text.strip() == "auto":
        return None
    match = LENGTH.fullmatch(text)
    if not match or match.group(2) == "%":
        raise MeshError(f"{where}: cannot read its {name}={text!r} (give a number, or px, in, cm, mm, pt, pc; "
                        f"not a percentage or em)")
    value = float(match.group(1)) * LENGTH_UNITS[match.group(2)]
    if not math.isfinite(value) or value < 0 and name not in ("x", "y", "cx", "cy"):
        raise MeshError(f"{where}: its {name}={text!r} is " + ("negative" if value < 0 else "not finite"))
    return value


def basic_shape(element, tag: str, where: str) -> str:
    """The path data that SVG defines a <rect>, <circle> or <ellipse> to be ("" for one of no
    area), its corners or quadrant points the nodes; clockwise on screen, as SVG draws them."""
    def get(name):
        value = shape_length(element, name, where)
        return 0.0 if value is None else value

    if tag == "rect":
        x, y, w, h = get("x"), get("y"), get("width"), get("height")
        rx, ry = shape_length(element, "rx", where), shape_length(element, "ry", where)
        if rx is None:
            rx = ry
        if ry is None:
            ry = rx
        rx, ry = min(rx or 0.0, w / 2), min(ry or 0.0, h / 2)
        if w <= 0 or h <= 0:
            return ""
        if rx <= 0 or ry <= 0:
            return f"M{x!r},{y!r} H{x + w!r} V{y + h!r} H{x!r} Z"
        arc = f"A{rx!r},{ry!r} 0 0 1"
        return (f"M{x + rx!r},{y!r} H{x + w - rx!r} {arc} {x + w!r},{y + ry!r} V{y + h - ry!r} "
                f"{arc} {x + w - rx!r},{y + h!r} H{x + rx!r} {arc} {x!r},{y + h - ry!r} V{y + ry!r} "
                f"{arc} {x + rx!r},{y!r} Z")
    cx, cy = get("cx"), get("cy")
    if tag == "circle":
        rx = ry = get("r")
    else:  # SVG 2: a missing or "auto" radius of an ellipse takes the other's value
        rx, ry = shape_length(element, "rx", where), shape_length(element, "ry", where)
        rx, ry = (ry if rx is None else rx) or 0.0, (rx if ry is None else ry) or 0.0
    if rx <= 0 or ry <= 0:
        return ""
    arc = f"A{rx!r},{ry!r} 0 0 1"
    return (f"M{cx + rx!r},{cy!r} {arc} {cx!r},{cy + ry!r} {arc} {cx - rx!r},{cy!r} "
            f"{arc} {cx!r},{cy - ry!r} {arc} {cx + rx!r},{cy!r} Z")


def polygon_subpaths(element, where: str, tag: str = "polygon"):
    """The one subpath of a <polygon> (closed) or a <polyline> (closed where its last point is
    its first, else open: an outline is never closed by guesswork)."""
    values = [float(x) for x in NUMBER.findall(element.get("points", ""))]
    if len(values) % 2:
        raise MeshError(f"{where}: its points attribute has an odd count of numbers")
    points = np.array(values, dtype=float).reshape(-1, 2)
    closed = True
    if tag == "polyline":
        closed = len(points) > 1 and bool(np.all(points[0] == points[-1]))
        points = points[:-1] if closed else points
    if len(points) < 1:
        return []
    segments = [("L", points[k], points[(k + 1) % len(points)]) for k in range(len(points) - (not closed))]
    return [(segments, points[0], closed)]
