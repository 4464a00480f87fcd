"""The picture of ``gpumorph check --plot``: source and target side by side (at one scale,
unless that would draw a mesh at less than half its fitted size: then each is fitted), the mesh
filled lightly (its edges drawn where triangles are big enough to show them), the dual loop
that proves a finding filled in orange with its path through the triangles' centroids, the
triangles of violating dual edges in purple, inverted target triangles in red, and the findings
written underneath."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from PIL import Image, ImageDraw

from gpumorph.plots.canvas import BACKGROUND, TEXT, font, text_width
from gpumorph.plots.raster import Panel, draw_segments, fill_dots, fill_triangles, triangle_pixel_areas

__all__ = ["COLORS", "DEFAULT_SIZE", "CheckPlot", "check_labels", "check_plot", "drawn_loop", "winding"]

# sRGB, 0-255: the mesh lightly, the drawn loop's triangles and path, violating dual edges, inverted triangles
COLORS = {"mesh": (214, 221, 233), "edge": (150, 160, 178), "loop": (255, 163, 26), "path": (150, 20, 20),
          "violation": (128, 60, 200), "inverted": (225, 20, 50)}
DEFAULT_SIZE = (1400, 760)
EDGE_LIMIT = 60_000  # mesh edges are drawn for at most this many triangles ...
EDGE_MIN_HEIGHT = 5.0  # ... of median height (twice the area over the longest edge) at least this, in pixels
DOT_AREA = 6.0  # highlighted triangles smaller than this (square pixels) also get a dot
_TITLE, _LINE, _MARGIN = 34, 20, 16
SHOWN_LOOPS = 3


@dataclass
class CheckPlot:
    """image: (H, W, 3) uint8; panels: the source's and the target's Panel (world to pixels);
    labels: the lines written under the panels; loop: the triangles of the loop drawn (or
    None); violations and inverted: the triangles highlighted as such."""

    image: np.ndarray
    panels: list
    labels: list
    loop: list | None = None
    violations: list = field(default_factory=list)
    inverted: list = field(default_factory=list)


def winding(value: float) -> str:
    """A winding number as the plot writes it: +1, -2, 0 (never -0)."""
    value = round(float(value), 6) + 0.0
    return "0" if value == 0 else f"{value:+g}"


def drawn_loop(report: dict) -> tuple[int, dict] | None:
    """(index, loop) of the loop the plot draws: the first that winds differently in source
    and target, else the first; None without loops."""
    loops = report.get("loops") or []
    for i, loop in enumerate(loops):
        if loop.get("winding_differs"):
            return i, loop
    return (0, loops[0]) if loops else None


def check_labels(report: dict) -> list[str]:
    """The lines the plot writes: each a fact of ``report`` (see morph.check)."""
    lines = []
    if report["coherent"]:
        lines.append("coherent: every dual edge has |a(T) - a(T')| < pi")
    else:
        listed = len(report.get("violating_edges", []))  # the report lists the first 1000
        which = "their triangles" if listed >= report["violations"] else f"the triangles of the first {listed}"
        lines.append(f"NOT coherent: {report['violations']} dual edge(s) with |a(T) - a(T')| >= pi under the "
                     f"{report['angles']} angle assignment; {which} in purple")
    drawn = drawn_loop(report)
    for i, loop in enumerate(report.get("loops", [])[:SHOWN_LOOPS]):
        a, b = loop["edge"]
        line = (f"loop {i + 1} through dual edge ({a}, {b}), {len(loop['triangles'])} triangles: winding "
                f"{winding(loop['winding_source'])} -> {winding(loop['winding_target'])}")
        if loop["winding_differs"]:
            line += " (differs)"
        if drawn is not None and drawn[0] == i:
            line += "; drawn in orange"
        lines.append(line)
    if drawn is not None and drawn[0] >= SHOWN_LOOPS:
        loop = drawn[1]
        lines.append(f"loop {drawn[0] + 1}, drawn in orange: winding {winding(loop['winding_source'])} -> "
                     f"{winding(loop['winding_target'])} (differs)")
    if report.get("winding_differs"):
        lines.append("a dual loop winds differently in source and target: no morph without degenerate "
                     "triangles exists")
    if report["inverted"]:
        lines.append(f"{len(report['inverted'])} target triangle(s) inverted relative to the source, in red")
    else:
        lines.append("no inverted target triangle")
    return lines


def _panels(pair, size, top: int, bottom: int) -> tuple[list[Panel], bool]:
    """Two panels side by side, each centred on its mesh's box, and whether they share one
    scale: they do unless a mesh would then fill less than half of what it fills alone (then
    each is fitted to its panel)."""
    width, height = size
    panel_w = (width - 3 * _MARGIN) / 2
    panel_h = height - top - bottom
    boxes = [(X.min(axis=0), X.max(axis=0)) for X in (pair.source, pair.target)]

    def fit(extent):
        sx = panel_w / extent[0] if extent[0] > 0 else np.inf
        sy = panel_h / extent[1] if extent[1] > 0 else np.inf
        return 0.94 * min(sx, sy) if np.isfinite(min(sx, sy)) else 1.0

    own = [fit(hi - lo) for lo, hi in boxes]
    shared = fit(np.max([hi - lo for lo, hi in boxes], axis=0))
    same = all(shared >= 0.5 * scale for scale in own)
    panels = []
    for i, (lo, hi) in enumerate(boxes):
        c = (lo + hi) / 2
        panels.append(Panel(float(c[0]), float(c[1]), _MARGIN + panel_w * (i + 0.5) + _MARGIN * i,
                            top + panel_h / 2, float(shared if same else own[i])))
    return panels, same


def _heights(Xp: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Each triangle's smallest height in pixels: twice its area over its longest edge."""
    longest = np.max([np.linalg.norm(Xp[F[:, (c + 1) % 3]] - Xp[F[:, c]], axis=1) for c in range(3)], axis=0)
    return 2 * triangle_pixel_areas(Xp, F) / np.where(longest > 0, longest, np.inf)


def _unique_edges(F: np.ndarray) -> np.ndarray:
    e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0)


def _highlight(image, Xp, F, tris, color) -> None:
    if not len(tris):
        return
    sub = F[np.asarray(tris, dtype=np.int64)]
    fill_triangles(image, Xp, sub, color)
    small = triangle_pixel_areas(Xp, sub) < DOT_AREA
    fill_dots(image, Xp[sub[small]].mean(axis=1), color, radius=1)


def check_plot(pair, report: dict, size=DEFAULT_SIZE, title: str | None = None) -> CheckPlot:
    """Draw ``report`` (morph.check of ``pair``) as a CheckPlot of ``size`` (width, height)."""
    width, height = (int(v) for v in size)
    labels = check_labels(report)
    bottom = _MARGIN + _LINE * (len(labels) + 1)
    panels, same = _panels(pair, (width, height), _TITLE, bottom)
    labels.append("both panels at the same scale" if same else
                  f"each panel fitted to its mesh (target drawn {panels[1].scale / panels[0].scale:.3g} times "
                  "the scale of the source)")
    F = np.asarray(pair.triangles, dtype=np.int64)
    image = np.empty((height, width, 3), dtype=np.uint8)
    image[:] = BACKGROUND
    drawn = drawn_loop(report)
    loop = list(drawn[1]["triangles"]) if drawn else None
    violations = sorted({int(t) for edge in report.get("violating_edges", []) for t in edge})
    inverted = list(report["inverted"])
    positions = []
    for panel, X in zip(panels, (pair.source, pair.target)):
        Xp = panel.to_pixels(X)
        positions.append(Xp)
        fill_triangles(image, Xp, F, COLORS["mesh"])
        if len(F) <= EDGE_LIMIT and np.median(_heights(Xp, F)) >= EDGE_MIN_HEIGHT:
            edges = _unique_edges(F)
            draw_segments(image, Xp[edges[:, 0]], Xp[edges[:, 1]], COLORS["edge"])
        if loop:
            _highlight(image, Xp, F, loop, COLORS["loop"])
        _highlight(image, Xp, F, violations, COLORS["violation"])
        _highlight(image, Xp, F, inverted, COLORS["inverted"])
    picture = Image.fromarray(image)
    draw = ImageDraw.Draw(picture)
    for i, (panel, Xp) in enumerate(zip(panels, positions)):
        name = ("source", "target")[i]
        if drawn:
            name += f"   (loop {drawn[0] + 1} winds {winding(drawn[1]['winding_' + name])})"
        if loop:
            path = Xp[F[loop]].mean(axis=1)
            points = [tuple(map(float, p)) for p in np.vstack([path, path[:1]])]
            thin = np.median(_heights(Xp, F[loop])) < 6  # small triangles: a fine path, or it hides them
            draw.line(points, fill=COLORS["path"], width=1 if thin else 2, joint="curve")
        draw.text((panel.x0 - text_width(name, 16) / 2, 8), name, fill=TEXT, font=font(16))
    if title:
        draw.text((width - _MARGIN - text_width(title, 13), 10), title, fill=(110, 110, 120), font=font(13))
    for k, line in enumerate(labels):
        draw.text((_MARGIN, height - bottom + 4 + _LINE * k), line, fill=TEXT, font=font(14))
    return CheckPlot(np.asarray(picture), panels, labels, loop, violations, inverted)
