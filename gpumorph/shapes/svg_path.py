"""SVG path data: the commands M L H V C S Q T A Z (absolute and relative) read into subpaths of
absolute segments, and the segments sampled into points (curves at least every given spacing;
arcs by their centre parameterisation, SVG 1.1 appendix F.6.5). :mod:`gpumorph.shapes.svg`
picks the element and makes the outline."""
from __future__ import annotations

import math
import re

import numpy as np

from gpumorph.mesh import MeshError

__all__ = ["NUMBER", "extent", "parse_path", "sample_segment"]

NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_ARGS = {"M": 2, "L": 2, "H": 1, "V": 1, "C": 6, "S": 4, "Q": 4, "T": 2, "A": 7, "Z": 0}


class _Scanner:
    """Numbers, flags and command letters of path data, in order."""

    def __init__(self, text: str, where: str):
        self.text, self.pos, self.where = text, 0, where

    def _skip(self):
        while self.pos < len(self.text) and self.text[self.pos] in " \t\r\n,":
            self.pos += 1

    def command(self):
        self._skip()
        if self.pos < len(self.text) and self.text[self.pos].isalpha():
            self.pos += 1
            return self.text[self.pos - 1]
        return None

    def at_end(self) -> bool:
        self._skip()
        return self.pos >= len(self.text)

    def number(self) -> float:
        self._skip()
        match = NUMBER.match(self.text, self.pos)
        if not match:
            raise MeshError(f"{self.where}: cannot read path data at {self.text[self.pos:self.pos + 20]!r}")
        self.pos = match.end()
        return float(match.group())

    def flag(self) -> float:
        self._skip()
        if self.pos < len(self.text) and self.text[self.pos] in "01":
            self.pos += 1
            return float(self.text[self.pos - 1])
        raise MeshError(f"{self.where}: an arc flag must be 0 or 1 at {self.text[self.pos:self.pos + 20]!r}")


def parse_path(d: str, where: str):
    """Subpaths as (segments, start, closed); a segment is (kind, points...) in absolute
    coordinates: ("L", p0, p1), ("C", p0, c1, c2, p1), ("Q", p0, c, p1), ("A", p0, rx, ry,
    phi, large, sweep, p1)."""
    scan = _Scanner(d, where)
    subpaths, segments = [], []
    current = start = np.zeros(2)
    last_cubic = last_quad = None
    command = None
    while not scan.at_end():
        letter = scan.command()
        if letter is not None:
            if letter.upper() not in _ARGS:
                raise MeshError(f"{where}: unknown path command {letter!r}")
            command = letter
        elif command is None:
            raise MeshError(f"{where}: path data must start with a command (M)")
        upper, relative = command.upper(), command.islower()
        origin = current if relative else np.zeros(2)
        if upper == "Z":
            if segments:
                if np.any(current != start):
                    segments.append(("L", current, start))
                subpaths.append((segments, start, True))
            segments, current = [], start
            last_cubic = last_quad = None
            command = None
            continue
        if upper == "A":
            rx, ry, phi = scan.number(), scan.number(), scan.number()
            large, sweep = scan.flag(), scan.flag()
            end = origin + [scan.number(), scan.number()]
            segments.append(("A", current, abs(rx), abs(ry), math.radians(phi), large, sweep, end))
        elif upper in "MLT":
            end = origin + [scan.number(), scan.number()]
            if upper == "M":
                if segments:
                    subpaths.append((segments, start, bool(np.all(current == start))))
                segments, start = [], end
                command = "l" if relative else "L"  # pairs after a moveto are lines
            elif upper == "L":
                segments.append(("L", current, end))
            else:
                control = 2 * current - last_quad if last_quad is not None else current
                segments.append(("Q", current, control, end))
        elif upper in "HV":
            value = scan.number()
            end = current.copy()
            axis = 0 if upper == "H" else 1
            end[axis] = value + (current[axis] if relative else 0.0)
            segments.append(("L", current, end))
        elif upper == "C":
            c1 = origin + [scan.number(), scan.number()]
            c2 = origin + [scan.number(), scan.number()]
            end = origin + [scan.number(), scan.number()]
            segments.append(("C", current, c1, c2, end))
        elif upper == "S":
            c2 = origin + [scan.number(), scan.number()]
            end = origin + [scan.number(), scan.number()]
            c1 = 2 * current - last_cubic if last_cubic is not None else current
            segments.append(("C", current, c1, c2, end))
        elif upper == "Q":
            c = origin + [scan.number(), scan.number()]
            end = origin + [scan.number(), scan.number()]
            segments.append(("Q", current, c, end))
        kind = segments[-1][0] if segments and upper != "M" else None
        last_cubic = segments[-1][3] if kind == "C" else None
        last_quad = segments[-1][2] if kind == "Q" else None
        current = end
    if segments:
        subpaths.append((segments, start, bool(np.all(current == start))))
    return subpaths


def sample_segment(segment, spacing: float) -> np.ndarray:
    """Points after the segment's start up to and including its end, (k, 2)."""
    kind, p0 = segment[0], segment[1]
    if kind == "L":
        return segment[2][None, :]
    if kind == "A":
        return _arc_points(*segment[1:], spacing=spacing)
    controls = np.array(segment[1:])
    length = float(np.hypot(*np.diff(controls, axis=0).T).sum())
    k = max(2, int(math.ceil(length / spacing)))
    t = np.linspace(0.0, 1.0, k + 1)[1:, None]
    if kind == "Q":
        c, p1 = segment[2], segment[3]
        return (1 - t) ** 2 * p0 + 2 * (1 - t) * t * c + t**2 * p1
    c1, c2, p1 = segment[2], segment[3], segment[4]
    return (1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * c1 + 3 * (1 - t) * t**2 * c2 + t**3 * p1


def _arc_centre(p0, rx, ry, phi, large, sweep, p1):
    """The arc's centre parameterisation (SVG 1.1, appendix F.6.5): (centre, rx, ry, theta0,
    delta), radii scaled up where they are too small to reach p1; None for a straight line (a
    radius of 0) or no segment at all (p0 == p1)."""
    if rx == 0 or ry == 0 or np.all(p0 == p1):
        return None
    cos_p, sin_p = math.cos(phi), math.sin(phi)
    hx, hy = (p0 - p1) / 2.0
    x1, y1 = cos_p * hx + sin_p * hy, -sin_p * hx + cos_p * hy
    grow = (x1 / rx) ** 2 + (y1 / ry) ** 2
    if grow > 1:
        rx, ry = rx * math.sqrt(grow), ry * math.sqrt(grow)
    num = rx * rx * ry * ry - rx * rx * y1 * y1 - ry * ry * x1 * x1
    den = rx * rx * y1 * y1 + ry * ry * x1 * x1
    coef = math.sqrt(max(0.0, num / den)) * (1.0 if large != sweep else -1.0)
    cx1, cy1 = coef * rx * y1 / ry, -coef * ry * x1 / rx
    mid = (p0 + p1) / 2.0
    centre = np.array([cos_p * cx1 - sin_p * cy1 + mid[0], sin_p * cx1 + cos_p * cy1 + mid[1]])
    theta0 = math.atan2((y1 - cy1) / ry, (x1 - cx1) / rx)
    theta1 = math.atan2((-y1 - cy1) / ry, (-x1 - cx1) / rx)
    delta = (theta1 - theta0) % (2 * math.pi)
    if not sweep and delta > 0:
        delta -= 2 * math.pi
    return centre, rx, ry, theta0, delta


def _arc_points(p0, rx, ry, phi, large, sweep, p1, k=None, spacing=None):
    """Points of the arc after p0 up to and including p1: k of them, or as many as spacing asks."""
    centre = _arc_centre(p0, rx, ry, phi, large, sweep, p1)
    if centre is None:
        return p1[None, :]
    (cx, cy), rx, ry, theta0, delta = centre
    if k is None:
        k = max(2, int(math.ceil(abs(delta) * max(rx, ry) / spacing)))
    cos_p, sin_p = math.cos(phi), math.sin(phi)
    theta = theta0 + delta * np.linspace(0.0, 1.0, k + 1)[1:]
    x = cx + rx * cos_p * np.cos(theta) - ry * sin_p * np.sin(theta)
    y = cy + rx * sin_p * np.cos(theta) + ry * cos_p * np.sin(theta)
    points = np.stack([x, y], axis=1)
    points[-1] = p1
    return points


def extent(closed) -> np.ndarray:
    """Points whose bounding box is the drawing's: the segments' end and control points, and
    for an arc points along it (its end points alone may lie close together on a large circle)."""
    points = []
    for segments, _, _ in closed:
        for s in segments:
            points.extend(p for p in s[1:] if np.ndim(p) == 1)
            if s[0] == "A":
                points.extend(_arc_points(*s[1:], k=64))
    return np.array(points)
