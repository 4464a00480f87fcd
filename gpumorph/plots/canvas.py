"""Simple drawing on a Pillow image: text in Pillow's default font, and line charts with axes,
ticks, labels and a legend (no plotting library needed)."""
from __future__ import annotations

import math

import numpy as np
from PIL import Image, ImageDraw, ImageFont

__all__ = ["BACKGROUND", "TEXT", "Chart", "font", "new_image", "nice_ticks", "text_width"]

BACKGROUND = (255, 255, 255)
TEXT = (25, 25, 30)
AXIS = (60, 60, 70)
GRID = (228, 228, 232)

_fonts = {}


def font(size: int = 14):
    """Pillow's default font at ``size`` px (its bitmap font where FreeType is missing)."""
    if size not in _fonts:
        try:
            _fonts[size] = ImageFont.load_default(size=size)
        except (TypeError, OSError, ImportError):  # old Pillow or no FreeType: the fixed bitmap font
            _fonts[size] = ImageFont.load_default()
    return _fonts[size]


def text_width(text: str, size: int = 14) -> int:
    left, _, right, _ = font(size).getbbox(text)
    return int(right - left)


def new_image(width: int, height: int) -> tuple[Image.Image, ImageDraw.ImageDraw]:
    image = Image.new("RGB", (int(width), int(height)), BACKGROUND)
    return image, ImageDraw.Draw(image)


def nice_ticks(lo: float, hi: float, count: int = 5) -> np.ndarray:
    """Round tick values (steps of 1, 2 or 5 times a power of ten) covering [lo, hi]."""
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return np.array([lo])
    raw = (hi - lo) / max(count, 1)
    power = 10.0 ** math.floor(math.log10(raw))
    step = next(m * power for m in (1, 2, 5, 10) if m * power >= raw)
    first = math.ceil(lo / step - 1e-9) * step
    ticks = np.arange(first, hi + step * 1e-9, step)
    return np.round(ticks / step) * step


def _tick_label(value: float, step: float) -> str:
    digits = max(0, -int(math.floor(math.log10(step)))) if step > 0 else 0
    return f"{value:.{digits}f}" if digits else f"{value:.0f}"


class Chart:
    """Axes in the box (x0, y0, x1, y1) of ``draw``'s image mapping ``xlim`` and ``ylim``
    (widened to round ticks) onto it, with a title, axis labels, ticks and a light grid."""

    def __init__(self, draw: ImageDraw.ImageDraw, box, xlim, ylim, *, title: str = "", xlabel: str = "",
                 ylabel: str = "", legend_below: bool = False):
        self.draw = draw
        self._points = []  # pixel positions of the lines drawn (where a legend would hide them)
        left, top, right, bottom = box
        # room for the tick labels (left, bottom), the title (top) and the axis labels
        self.box = (left + 62, top + 26, right - 12, bottom - (70 if legend_below else 44))
        lo, hi = float(ylim[0]), float(ylim[1])
        if not hi > lo:
            lo, hi = lo - 0.5, hi + 0.5
        pad = 0.05 * (hi - lo)
        self.yticks = nice_ticks(lo - pad, hi + pad)
        step = self.yticks[1] - self.yticks[0] if len(self.yticks) > 1 else 1.0
        self.ylim = (min(lo - pad, self.yticks[0]), max(hi + pad, self.yticks[-1]))
        self.xlim = (float(xlim[0]), float(xlim[1]))
        self.xticks = nice_ticks(*self.xlim)
        bx0, by0, bx1, by1 = self.box
        for y in self.yticks:
            py = self.to_pixels(self.xlim[0], y)[1]
            draw.line([(bx0, py), (bx1, py)], fill=GRID)
            draw.line([(bx0 - 5, py), (bx0, py)], fill=AXIS)
            label = _tick_label(y, step)
            draw.text((bx0 - 8 - text_width(label, 12), py - 7), label, fill=TEXT, font=font(12))
        xstep = self.xticks[1] - self.xticks[0] if len(self.xticks) > 1 else 1.0
        for x in self.xticks:
            px = self.to_pixels(x, self.ylim[0])[0]
            draw.line([(px, by1), (px, by1 + 5)], fill=AXIS)
            label = _tick_label(x, xstep)
            draw.text((px - text_width(label, 12) / 2, by1 + 7), label, fill=TEXT, font=font(12))
        draw.rectangle([bx0, by0, bx1, by1], outline=AXIS)
        draw.text(((bx0 + bx1) / 2 - text_width(title, 15) / 2, top + 4), title, fill=TEXT, font=font(15))
        draw.text(((bx0 + bx1) / 2 - text_width(xlabel, 13) / 2, by1 + 24), xlabel, fill=TEXT, font=font(13))
        draw.text((left + 2, by0 - 18), ylabel, fill=TEXT, font=font(12))

    def to_pixels(self, x, y):
        bx0, by0, bx1, by1 = self.box
        (xa, xb), (ya, yb) = self.xlim, self.ylim
        px = bx0 + (np.asarray(x, dtype=np.float64) - xa) / (xb - xa) * (bx1 - bx0)
        py = by1 - (np.asarray(y, dtype=np.float64) - ya) / (yb - ya) * (by1 - by0)
        return px, py

    def line(self, xs, ys, color, width: int = 3) -> None:
        px, py = self.to_pixels(xs, ys)
        points = [(float(a), float(b)) for a, b in zip(px, py) if math.isfinite(a) and math.isfinite(b)]
        if len(points) > 1:  # a legend must not hide the segments between the points either
            P = np.array(points)
            f = np.linspace(0, len(P) - 1, 8 * len(P))
            self._points.extend(zip(np.interp(f, np.arange(len(P)), P[:, 0]), np.interp(f, np.arange(len(P)), P[:, 1])))
        self._points.extend(points)
        if len(points) > 1:
            self.draw.line(points, fill=color, width=width, joint="curve")
        elif points:
            x, y = points[0]
            self.draw.ellipse([x - width, y - width, x + width, y + width], fill=color)

    def hline(self, y: float, color, dash: int = 6) -> None:
        """A dashed horizontal line at ``y`` (where it lies inside the axes)."""
        if not self.ylim[0] <= y <= self.ylim[1]:
            return
        bx0, _, bx1, _ = self.box
        py = float(self.to_pixels(self.xlim[0], y)[1])
        for x in range(int(bx0), int(bx1), 2 * dash):
            self.draw.line([(x, py), (min(x + dash, bx1), py)], fill=color)

    def legend(self, entries, corner: str = "best") -> None:
        """Entries (label, colour) as short lines with their labels in a corner of the axes
        ("upper right", ..., "best": the corner that hides the fewest points of the lines, or
        "below": in a row under the x axis's label, outside the axes: legend_below makes room)."""
        bx0, by0, bx1, by1 = self.box
        if corner == "below":
            widths = [text_width(label, 13) + 60 for label, _ in entries]
            x = (bx0 + bx1) / 2 - sum(widths) / 2
            row = by1 + 54
            for (label, color), w in zip(entries, widths):
                self.draw.line([(x, row), (x + 24, row)], fill=color, width=3)
                self.draw.text((x + 30, row - 8), label, fill=TEXT, font=font(13))
                x += w
            return
        width = max(text_width(label, 13) for label, _ in entries) + 44
        height = 20 * len(entries) + 8

        def place(name):
            x = bx1 - width - 8 if "right" in name else bx0 + 8
            y = by0 + 8 if "upper" in name else by1 - height - 8
            return x, y

        if corner == "best":
            points = np.array(self._points).reshape(-1, 2)

            def hidden(name):
                x, y = place(name)
                inside = ((points[:, 0] >= x - 4) & (points[:, 0] <= x + width + 4) & (points[:, 1] >= y - 4)
                          & (points[:, 1] <= y + height + 4))
                return int(inside.sum())

            corner = min(("upper right", "upper left", "lower right", "lower left"), key=hidden)
        x, y = place(corner)
        self.draw.rectangle([x, y, x + width, y + height], fill=BACKGROUND, outline=GRID)
        for i, (label, color) in enumerate(entries):
            row = y + 14 + 20 * i
            self.draw.line([(x + 8, row), (x + 32, row)], fill=color, width=3)
            self.draw.text((x + 38, row - 8), label, fill=TEXT, font=font(13))
