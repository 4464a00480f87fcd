"""Where an SVG element's contents go in its parent's user units: its transform (SVG's
attribute, or CSS's property from a style or a sheet), and a nested <svg>'s viewport (its x, y,
width and height, and its viewBox fitted in by preserveAspectRatio), as SVG defines them. As
browsers do, a viewport value that cannot be read is taken as absent."""
from __future__ import annotations

import math
import re

import numpy as np

from gpumorph.mesh import MeshError
from gpumorph.shapes.svg_path import NUMBER

__all__ = ["LENGTH_UNITS", "parse_transform", "viewport_drawn", "viewport_size", "viewport_transform"]

_LENGTH = re.compile(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(px|in|cm|mm|pt|pc|%)?\s*")
# user units (px) per unit of an absolute length, as CSS defines them
LENGTH_UNITS = {None: 1.0, "px": 1.0, "in": 96.0, "cm": 96.0 / 2.54, "mm": 96.0 / 25.4, "pt": 96.0 / 72.0, "pc": 16.0}
_ALIGN = {"Min": 0.0, "Mid": 0.5, "Max": 1.0}
_ALIGNS = re.compile(r"x(Min|Mid|Max)Y(Min|Mid|Max)")
# SVG's transform functions, and CSS's (a transform in a style or a sheet), with CSS's units
_TRANSFORM = re.compile(r"(matrix|translate[XY]?|scale[XY]?|rotate|skew[XY]?)\s*\(([^)]*)\)")
_ARGUMENT = re.compile(rf"({NUMBER.pattern})\s*(px|deg|rad|turn|grad)?")
# an argument in SVG's units: lengths in px (user units), angles in degrees
_ARGUMENT_UNITS = {None: 1.0, "px": 1.0, "deg": 1.0, "rad": 180.0 / math.pi, "turn": 360.0, "grad": 0.9}


def _length(element, name: str, reference: float | None, default):
    """A viewport attribute in user units: a number, a length, or a percentage of
    ``reference`` (the parent viewport's width or height; ``default`` where that is unknown);
    ``default`` where absent or unreadable (a width or height below 0 too)."""
    match = _LENGTH.fullmatch(element.get(name, ""))
    if not match:
        return default
    if match.group(2) == "%":
        if reference is None:
            return default
        value = float(match.group(1)) / 100.0 * reference
    else:
        value = float(match.group(1)) * LENGTH_UNITS[match.group(2)]
    return value if math.isfinite(value) and (value >= 0 or name in ("x", "y")) else default


def _aspect(element) -> tuple[str, str]:
    """preserveAspectRatio as (align, meet or slice); SVG's default (xMidYMid, meet) where it
    is absent or not of its grammar ([defer] <align> [meet | slice])."""
    words = element.get("preserveAspectRatio", "").split()
    words = words[1:] if words[:1] == ["defer"] else words
    if not 1 <= len(words) <= 2 or not (words[0] == "none" or _ALIGNS.fullmatch(words[0])):
        return "xMidYMid", "meet"
    if len(words) == 2 and words[1] not in ("meet", "slice"):
        return "xMidYMid", "meet"
    return words[0], words[1] if len(words) == 2 else "meet"


def _view_box(element):
    box = [float(v) for v in NUMBER.findall(element.get("viewBox", ""))]
    return box if len(box) == 4 and all(math.isfinite(v) for v in box) and box[2] > 0 and box[3] > 0 else None


def viewport_drawn(element, parent) -> bool:
    """False for a nested <svg> of width or height 0, which SVG does not draw."""
    pw, ph = parent if parent is not None else (None, None)
    return _length(element, "width", pw, pw) != 0 and _length(element, "height", ph, ph) != 0


def viewport_size(element, parent) -> tuple[float, float] | None:
    """The user-unit size that percentages inside ``element`` (a nested <svg>) refer to: its
    viewBox's, else its own width and height (the parent's where absent); None if unknown.
    ``parent``: the parent viewport's (width, height), or None."""
    box = _view_box(element)
    if box is not None:
        return box[2], box[3]
    pw, ph = parent if parent is not None else (None, None)
    width, height = _length(element, "width", pw, pw), _length(element, "height", ph, ph)
    return None if width is None or height is None else (width, height)


def viewport_transform(element, parent) -> np.ndarray:
    """The 3x3 matrix from a nested <svg>'s user units to its parent's: translate(x, y), then
    its viewBox mapped into its width and height as ``preserveAspectRatio`` says (default
    xMidYMid meet). ``parent``: the parent viewport's (width, height), for percentages and an
    absent width or height (SVG's 100 %), or None where unknown (then a viewBox without its own
    width and height is taken at its own size). The viewport's clip is not applied."""
    pw, ph = parent if parent is not None else (None, None)
    x, y = _length(element, "x", pw, 0.0), _length(element, "y", ph, 0.0)
    matrix = np.array([[1.0, 0.0, x], [0.0, 1.0, y], [0.0, 0.0, 1.0]])
    box = _view_box(element)
    if box is None:
        return matrix
    bx, by, bw, bh = box
    width, height = _length(element, "width", pw, pw), _length(element, "height", ph, ph)
    width, height = bw if width is None else width, bh if height is None else height
    align, fit = _aspect(element)
    if align == "none":
        sx, sy, dx, dy = width / bw, height / bh, 0.0, 0.0
    else:
        match = _ALIGNS.fullmatch(align)
        ax, ay = _ALIGN[match.group(1)], _ALIGN[match.group(2)]
        sx = sy = (max if fit == "slice" else min)(width / bw, height / bh)
        dx, dy = (width - bw * sx) * ax, (height - bh * sy) * ay
    return matrix @ np.array([[sx, 0.0, dx - bx * sx], [0.0, sy, dy - by * sy], [0.0, 0.0, 1.0]])


def parse_transform(text: str) -> np.ndarray:
    """The matrix of an SVG transform attribute, or of a CSS transform (px lengths; angles in
    deg, rad, turn or grad; translateX/Y, scaleX/Y, skew); "none" and "" are the identity."""
    total = np.eye(3)
    for name, args in _TRANSFORM.findall(text):
        v = [float(x) * _ARGUMENT_UNITS[unit or None] for x, unit in _ARGUMENT.findall(args)]
        m = np.eye(3)
        if name in ("translateX", "translateY", "scaleX", "scaleY") and v:
            rest = 0.0 if name.startswith("translate") else 1.0
            name, v = name[:-1], ([v[0], rest] if name.endswith("X") else [rest, v[0]])
        try:
            if name == "matrix":
                m[:2, :] = np.array(v[:6]).reshape(3, 2).T
            elif name == "translate":
                m[0, 2], m[1, 2] = v[0], (v[1] if len(v) > 1 else 0.0)
            elif name == "scale":
                m[0, 0], m[1, 1] = v[0], (v[1] if len(v) > 1 else v[0])
            elif name == "skew":
                m[0, 1], m[1, 0] = math.tan(math.radians(v[0])), math.tan(math.radians(v[1] if len(v) > 1 else 0.0))
            elif name == "rotate":
                a = math.radians(v[0])
                r = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
                if len(v) >= 3:
                    t, back = np.eye(3), np.eye(3)
                    t[:2, 2], back[:2, 2] = v[1:3], [-v[1], -v[2]]
                    r = t @ r @ back
                m = r
            elif name == "skewX":
                m[0, 1] = math.tan(math.radians(v[0]))
            else:
                m[1, 0] = math.tan(math.radians(v[0]))
        except (IndexError, ValueError):
            raise MeshError(f"cannot read the SVG transform {name}({args})") from None
        total = total @ m
    return total
