"""A nested <svg>'s viewport: where its contents go in its parent's user units (its x, y,
width and height, and its viewBox fitted in by preserveAspectRatio), as SVG defines it. As
browsers do, a value that cannot be read is taken as absent."""
from __future__ import annotations

import math
import re

import numpy as np

from gpumorph.shapes.svg_path import NUMBER

__all__ = ["LENGTH_UNITS", "viewport_size", "viewport_transform"]

_LENGTH = re.compile(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(px|in|cm|mm|pt|pc|%)?\s*")
# user units (px) per unit of an absolute length, as CSS defines them
LENGTH_UNITS = {None: 1.0, "px": 1.0, "in": 96.0, "cm": 96.0 / 2.54, "mm": 96.0 / 25.4, "pt": 96.0 / 72.0, "pc": 16.0}
_ALIGN = {"Min": 0.0, "Mid": 0.5, "Max": 1.0}


def _length(element, name: str, reference: float | None, default):
    """A viewport attribute in user units: a number, a length, or a percentage of
    ``reference`` (the parent viewport's width or height; ``default`` where that is unknown);
    ``default`` where absent or unreadable (a width or height below 0 too)."""
    match = _LENGTH.fullmatch(element.get(name, ""))
    if not match:
        return default
    if match.group(2) == "%":
        return default if reference is None else float(match.group(1)) / 100.0 * reference
    value = float(match.group(1)) * LENGTH_UNITS[match.group(2)]
    return value if math.isfinite(value) and (value >= 0 or name in ("x", "y")) else default


def _view_box(element):
    box = [float(v) for v in NUMBER.findall(element.get("viewBox", ""))]
    return box if len(box) == 4 and all(math.isfinite(v) for v in box) and box[2] > 0 and box[3] > 0 else None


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
    words = element.get("preserveAspectRatio", "").split()
    words = words[1:] if words[:1] == ["defer"] else words
    match = re.fullmatch(r"x(Min|Mid|Max)Y(Min|Mid|Max)", words[0]) if words else None
    if words[:1] == ["none"]:
        sx, sy, dx, dy = width / bw, height / bh, 0.0, 0.0
    else:
        ax, ay = (_ALIGN[match.group(1)], _ALIGN[match.group(2)]) if match else (0.5, 0.5)
        sx = sy = (max if words[1:2] == ["slice"] else min)(width / bw, height / bh)
        dx, dy = (width - bw * sx) * ax, (height - bh * sy) * ay
    return matrix @ np.array([[sx, 0.0, dx - bx * sx], [0.0, sy, dy - by * sy], [0.0, 0.0, 1.0]])
