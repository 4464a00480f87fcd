"""Where an SVG element's contents go in its parent's user units: its transform (SVG's
attribute, or CSS's property from a style or a sheet), a nested <svg>'s viewport (its x, y,
width and height, and its viewBox fitted in by preserveAspectRatio), and what a <use> clones
(moved by its x and y; a <symbol> fitted into its width and height), as SVG defines them. As
browsers do, a viewport value that cannot be read is taken as absent."""
from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

import numpy as np

from gpumorph.mesh import MeshError
from gpumorph.shapes.svg_path import NUMBER

__all__ = ["LENGTH", "LENGTH_UNITS", "MAX_CLONES", "MAX_USE_DEPTH", "cyclic_uses", "element_ids",
           "parse_css_transform", "parse_transform", "symbol_viewport", "use_offset", "use_target",
           "viewport_drawn", "viewport_size", "viewport_transform"]

MAX_USE_DEPTH = 32  # a <use> of a <use> of ...: deeper than any drawing needs
MAX_CLONES = 100_000  # clones a walk expands, at most: uses of uses grow as a power

# a length: a number, and a unit or a percentage
LENGTH = re.compile(rf"\s*({NUMBER.pattern})\s*(px|in|cm|mm|pt|pc|%)?\s*")
# user units (px) per unit of an absolute length, as CSS defines them
LENGTH_UNITS = {None: 1.0, "px": 1.0, "in": 96.0, "cm": 96.0 / 2.54, "mm": 96.0 / 25.4, "pt": 96.0 / 72.0, "pc": 16.0}
_ALIGN = {"Min": 0.0, "Mid": 0.5, "Max": 1.0}
_ALIGNS = re.compile(r"x(Min|Mid|Max)Y(Min|Mid|Max)")
# SVG's transform functions (the attribute: numbers in user units and degrees), and CSS's (the
# property, from a style or a sheet: lengths and angles with their units)
_TRANSFORM = re.compile(r"(matrix|translate|scale|rotate|skewX|skewY)\s*\(([^)]*)\)")
_CSS_TRANSFORM = re.compile(r"\s*([A-Za-z]+)\s*\(([^)]*)\)\s*")
_CSS_ARGUMENT = re.compile(rf"\s*({NUMBER.pattern})([A-Za-z%]*)\s*")
_ANGLES = {"deg": 1.0, "rad": 180.0 / math.pi, "turn": 360.0, "grad": 0.9}
# each CSS function: the kind of its arguments, how many it takes, and SVG's function for them
_CSS_FUNCTIONS = {"matrix": ("number", 6, 6), "translate": ("length", 1, 2), "translateX": ("length", 1, 1),
                  "translateY": ("length", 1, 1), "scale": ("scale", 1, 2), "scaleX": ("scale", 1, 1),
                  "scaleY": ("scale", 1, 1), "rotate": ("angle", 1, 1), "skew": ("angle", 1, 2),
                  "skewX": ("angle", 1, 1), "skewY": ("angle", 1, 1)}


def _length(element, name: str, reference: float | None, default):
    """A viewport attribute in user units: a number, a length, or a percentage of
    ``reference`` (the parent viewport's width or height; ``default`` where that is unknown);
    ``default`` where absent or unreadable (a width or height below 0 too)."""
    match = LENGTH.fullmatch(element.get(name, ""))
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
    """False for a nested <svg> of width or height 0, or whose viewBox has a width or height
    of 0, which SVG does not draw."""
    pw, ph = parent if parent is not None else (None, None)
    box = [float(v) for v in NUMBER.findall(element.get("viewBox", ""))]
    if len(box) == 4 and (box[2] == 0 or box[3] == 0):
        return False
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
    """The matrix of an SVG transform attribute (matrix, translate, scale, rotate, skewX,
    skewY; numbers in user units and degrees); "" is the identity."""
    total = np.eye(3)
    for name, args in _TRANSFORM.findall(text):
        total = total @ _matrix(name, [float(x) for x in NUMBER.findall(args)], f"{name}({args})")
    return total


def parse_css_transform(text: str) -> np.ndarray | None:
    """The matrix of a CSS ``transform`` value (matrix, translate, translateX/Y, scale,
    scaleX/Y, rotate, skew, skewX/Y; lengths in px, in, cm, mm, pt or pc, angles in deg, rad,
    turn or grad, scales as numbers or percentages; "none" the identity), or None where the
    value is not one CSS reads or needs a box to resolve (a percentage length, em, a 3-D
    function): a browser then drops the declaration."""
    text = text.strip()
    if text == "none":
        return np.eye(3)
    total, position = np.eye(3), 0
    while position < len(text):
        call = _CSS_TRANSFORM.match(text, position)
        if call is None or call.group(1) not in _CSS_FUNCTIONS:
            return None
        position = call.end()
        name, kind, least, most = call.group(1), *_CSS_FUNCTIONS[call.group(1)]
        values = []
        for argument in call.group(2).split(","):
            match = _CSS_ARGUMENT.fullmatch(argument)
            if match is None:
                return None
            value, unit = float(match.group(1)), match.group(2)
            if kind == "length" and (unit in LENGTH_UNITS or (unit == "" and value == 0)):
                values.append(value * LENGTH_UNITS.get(unit or None, 1.0))
            elif kind == "angle" and (unit in _ANGLES or (unit == "" and value == 0)):
                values.append(value * _ANGLES.get(unit, 1.0))
            elif kind == "scale" and unit in ("", "%"):
                values.append(value / 100.0 if unit == "%" else value)
            elif kind == "number" and unit == "":
                values.append(value)
            else:
                return None
        if not least <= len(values) <= most:
            return None
        if name in ("translateX", "scaleX"):
            name, values = name[:-1], [values[0], 0.0 if name == "translateX" else 1.0]
        elif name in ("translateY", "scaleY"):
            name, values = name[:-1], [0.0 if name == "translateY" else 1.0, values[0]]
        total = total @ _matrix(name, values, call.group(0))
    return total


def _matrix(name: str, v: list, what: str) -> np.ndarray:
    m = np.eye(3)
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
            m = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
            if len(v) >= 3:
                t, back = np.eye(3), np.eye(3)
                t[:2, 2], back[:2, 2] = v[1:3], [-v[1], -v[2]]
                m = t @ m @ back
        elif name == "skewX":
            m[0, 1] = math.tan(math.radians(v[0]))
        else:
            m[1, 0] = math.tan(math.radians(v[0]))
    except (IndexError, ValueError):
        raise MeshError(f"cannot read the SVG transform {what.strip()}") from None
    return m


def use_target(use) -> str:
    """The id a <use> points at ("" where it points at none in this file)."""
    href = use.get("href") or use.get("{http://www.w3.org/1999/xlink}href") or ""
    return href[1:] if href.startswith("#") else ""


def use_offset(use, parent) -> np.ndarray:
    """translate(x, y) of a <use> (lengths or percentages of ``parent``, the viewport's size)."""
    pw, ph = parent if parent is not None else (None, None)
    return np.array([[1.0, 0.0, _length(use, "x", pw, 0.0)], [0.0, 1.0, _length(use, "y", ph, 0.0)], [0.0, 0.0, 1.0]])


def symbol_viewport(element, use) -> ET.Element:
    """A stand-in <svg> for a cloned <symbol> or <svg>: its viewBox and preserveAspectRatio
    (an <svg>'s x and y too), and the <use>'s width and height where it gives them, else the
    element's (SVG's 100 % where neither does); the <use>'s x and y are use_offset's."""
    keep = ("viewBox", "preserveAspectRatio") + (("x", "y", "width", "height") if _tag(element) == "svg" else ())
    attrib = {k: v for k, v in element.attrib.items() if k in keep}
    attrib.update({k: use.get(k) for k in ("width", "height") if use.get(k) is not None})
    return ET.Element("svg", attrib)


def _tag(element) -> str | None:
    return element.tag.rsplit("}", 1)[-1] if isinstance(element.tag, str) else None


def element_ids(root) -> dict:
    """{id: element}, the first element of each id winning, as getElementById finds it."""
    ids = {}
    for element in root.iter():
        if element.get("id"):
            ids.setdefault(element.get("id"), element)
    return ids


def cyclic_uses(root, ids) -> set:
    """The id() of each <use> whose clone would hold itself, directly or through other uses
    (SVG 2: such a use is not drawn)."""
    uses = [e for e in root.iter() if _tag(e) == "use"]
    refers = {}  # id(use) -> the uses inside what it clones
    for use in uses:
        target = ids.get(use_target(use))
        refers[id(use)] = [] if target is None else [id(e) for e in target.iter() if _tag(e) == "use"]
    cyclic = set()
    for use in uses:
        seen, todo = set(), list(refers[id(use)])
        while todo:
            other = todo.pop()
            if other == id(use):
                cyclic.add(id(use))
                break
            if other not in seen:
                seen.add(other)
                todo.extend(refers.get(other, ()))
    return cyclic
