"""Colormaps for rotation angles: tables built from formulas in Oklab (Ottosson 2020), where
equal distances are roughly equally visible differences."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gpumorph.errors import UsageError

__all__ = ["COLORMAPS", "Colormap", "colormap_colors", "colormap_range", "get_colormap", "solid_colormap"]

def _oklab_to_linear_srgb(lab: np.ndarray) -> np.ndarray:
    L, a, b = lab[..., 0], lab[..., 1], lab[..., 2]
    l_ = L + 0.3963377774 * a + 0.2158037573 * b
    m_ = L - 0.1055613458 * a - 0.0638541728 * b
    s_ = L - 0.0894841775 * a - 1.2914855480 * b
    l, m, s = l_**3, m_**3, s_**3
    return np.stack(
        [
            4.0767416621 * l - 3.3077115913 * m + 0.2309699292 * s,
            -1.2684380046 * l + 2.6097574011 * m - 0.3413193965 * s,
            -0.0041960863 * l - 0.7034186147 * m + 1.7076147010 * s,
        ],
        axis=-1,
    )


def _linear_to_srgb(rgb: np.ndarray) -> np.ndarray:
    rgb = np.clip(rgb, 0.0, 1.0)
    return np.where(rgb <= 0.0031308, 12.92 * rgb, 1.055 * np.power(rgb, 1.0 / 2.4) - 0.055)


def _max_chroma(L: np.ndarray, hue: np.ndarray) -> np.ndarray:
    """Largest Oklab chroma at lightness L and hue (radians) that stays inside sRGB."""
    lo, hi = np.zeros_like(hue), np.full_like(hue, 0.5)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        rgb = _oklab_to_linear_srgb(np.stack([L, mid * np.cos(hue), mid * np.sin(hue)], axis=-1))
        inside = np.all((rgb >= 0.0) & (rgb <= 1.0), axis=-1)
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    return lo


def _resample_by_arc_length(lab: np.ndarray, count: int, closed: bool) -> np.ndarray:
    """Equal Oklab distance between consecutive entries: the map is perceptually even."""
    points = np.concatenate([lab, lab[:1]]) if closed else lab
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    targets = np.linspace(0.0, arc[-1], count, endpoint=not closed)
    return np.stack([np.interp(targets, arc, points[:, k]) for k in range(3)], axis=-1)


def _cyclic_table(count: int = 256) -> np.ndarray:
    # A circle of constant lightness and chroma: every step of angle is the same visible step.
    # L = 0.75 is where the smallest in-gamut chroma over all hues peaks (about 0.127).
    lightness, chroma, hue0 = 0.75, 0.12, math.radians(250.0)
    hue = hue0 + np.linspace(0.0, 2.0 * math.pi, count, endpoint=False)
    lab = np.stack([np.full(count, lightness), chroma * np.cos(hue), chroma * np.sin(hue)], axis=-1)
    return _linear_to_srgb(_oklab_to_linear_srgb(lab))


def _sequential_table(count: int = 256) -> np.ndarray:
    # Dark blue-violet to light yellow: lightness rises linearly, hue turns through blue and
    # green (as viridis does), chroma kept inside the sRGB gamut.
    s = np.linspace(0.0, 1.0, 1024)
    lightness = 0.30 + 0.63 * s
    hue = np.radians(295.0 - 190.0 * s)
    chroma = np.minimum(0.10 + 0.08 * s, 0.92 * _max_chroma(lightness, hue))
    lab = np.stack([lightness, chroma * np.cos(hue), chroma * np.sin(hue)], axis=-1)
    return _linear_to_srgb(_oklab_to_linear_srgb(_resample_by_arc_length(lab, count, closed=False)))


@dataclass(frozen=True)
class Colormap:
    """A colormap table and how angles map onto it.

    table: (k, 3) float32 sRGB in [0, 1]. ``span``: ``"period"`` (cyclic: the table is one turn,
    2*pi), ``"morph"`` (sequential over the morph's whole range of t*a for t in [0, 1], i.e.
    [min(0, min a), max(0, max a)]: the same scale in every frame) or ``"frame"`` (sequential over
    this frame's [min t*a, max t*a]).
    """

    name: str
    table: np.ndarray
    span: str

    @property
    def cyclic(self) -> bool:
        return self.span == "period"


COLORMAPS = {
    "cyclic": ("period", _cyclic_table),
    "sequential": ("morph", _sequential_table),
    "sequential-frame": ("frame", _sequential_table),
}


def get_colormap(colormap) -> Colormap:
    """A name from :data:`COLORMAPS` (or a :class:`Colormap`, e.g. :func:`solid_colormap`'s) ->
    :class:`Colormap`."""
    if isinstance(colormap, Colormap):
        return colormap
    if not isinstance(colormap, str) or colormap not in COLORMAPS:
        raise UsageError(f"colormap {colormap!r} is not one of {', '.join(COLORMAPS)} (or a Colormap)")
    span, build = COLORMAPS[colormap]
    return Colormap(name=colormap, table=build().astype(np.float32), span=span)


def solid_colormap(color) -> Colormap:
    """Every triangle in one colour, (r, g, b) sRGB in [0, 1] (``render --fill``): a two-entry
    table of that colour, whatever the angles."""
    try:
        rgb = np.array([float(v) for v in color], dtype=np.float64)
    except (TypeError, ValueError):
        rgb = None
    if rgb is None or rgb.shape != (3,) or not np.all((rgb >= 0.0) & (rgb <= 1.0)):
        raise UsageError(f"fill colour {color!r} must be three numbers in [0, 1]")
    return Colormap(name="solid", table=np.array([rgb, rgb], dtype=np.float32), span="morph")


def colormap_range(colormap, angles, t: float) -> tuple[float, float]:
    """(lo, hi) of the values that a sequential map spans in frame t ((0, 2*pi) when cyclic)."""
    colormap = get_colormap(colormap)
    angles = np.asarray(angles, dtype=np.float32)
    if colormap.span == "period" or len(angles) == 0:
        return (0.0, 2.0 * math.pi)
    if colormap.span == "morph":
        return (min(0.0, float(angles.min())), max(0.0, float(angles.max())))
    values = np.float32(t) * angles
    return (float(values.min()), float(values.max()))


def colormap_colors(colormap, angles, t: float) -> np.ndarray:
    """The colour of each triangle in frame t: (m,) angles -> (m, 3) float sRGB in [0, 1].

    The Python twin of ``lookup()`` in shaders/colormap_lookup.glsl, in the same float32 arithmetic.
    """
    colormap = get_colormap(colormap)
    table = colormap.table.astype(np.float64)
    n = len(table)
    values = np.float32(t) * np.asarray(angles, dtype=np.float32)
    if colormap.cyclic:
        x = values / np.float32(2.0 * math.pi) * np.float32(n)
        x = x - np.float32(n) * np.floor(x / np.float32(n))
        i = np.minimum(np.floor(x).astype(np.int64), n - 1)
        f = (x - i)[:, None]
        return table[i] * (1.0 - f) + table[(i + 1) % n] * f
    lo, hi = (np.float32(v) for v in colormap_range(colormap, angles, t))
    span = hi - lo
    u = np.clip((values - lo) / span, 0.0, 1.0) if span > 0 else np.full_like(values, 0.5)
    x = u * np.float32(n - 1)
    i = np.minimum(np.floor(x).astype(np.int64), n - 2)
    f = (x - i)[:, None]
    return table[i] * (1.0 - f) + table[i + 1] * f

